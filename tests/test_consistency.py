"""Issue 18: length references and seats that cannot be right are refused (exit 2, named, nothing
written), through the command line (``armcal.cli.main``, in this process: the process boundary
is not the subject) on ``armcal simulate-poses`` data with known truth; a verification on the
calibration's own poses is not a verification."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

import pytest

from armcal import cli
from armcal.calib.paramfile import read_parameter_file

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")


@dataclass(frozen=True)
class Done:
    """What a command left: its exit status and its two streams."""

    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def armcal(capfd):
    """``armcal(*argv, cwd=folder)``: the command run in ``folder``, what it printed."""

    def run(*argv: str, cwd: Path) -> Done:
        capfd.readouterr()
        with contextlib.chdir(cwd):
            status = cli.main(list(argv))
        out, err = capfd.readouterr()
        return Done(status, out, err)

    return run


def quiet(*argv: str, cwd: Path) -> int:
    """A command run in ``cwd`` for its files (a module fixture has no capture of its own)."""
    with contextlib.chdir(cwd):
        return cli.main(list(argv))


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """Three seats with a 300 mm bar at A-B and at C-B (both truly 300 mm); seat C of another
    arm (seed 1) beside seats A and B of arm 0."""
    here = tmp_path_factory.mktemp("consistency")
    bars = ["--length", "A-B=300", "--length", "C-B=300"]
    assert quiet("simulate-poses", "--seats", "A,B,C", "--poses-per-seat", "40", *bars,
                 "--out", "abc.csv", "--truth", "truth.toml", cwd=here) == 0  # fmt: skip
    assert quiet("simulate-poses", "--seats", "A,B", "--poses-per-seat", "40", "--length",
                 "A-B=300", "--out", "ab.csv", cwd=here) == 0  # fmt: skip
    assert quiet("simulate-poses", "--seats", "C", "--poses-per-seat", "40", "--seed", "1",
                 "--out", "c1.csv", cwd=here) == 0  # fmt: skip
    ab, c1 = (here / "ab.csv").read_text(), (here / "c1.csv").read_text()
    (here / "mixed.csv").write_text(ab + c1.split("\n", 1)[1])
    return here


@pytest.fixture
def solve(armcal):
    """``solve(folder, poses, *lengths)``: ``armcal solve`` of ``poses`` with those bars."""

    def run(folder: Path, poses: str, *lengths: str) -> Done:
        argv = ["solve", poses, "--algo", "lm", "--out", "p.toml", "--db", "r.sqlite"]
        argv += ["--tol-point-mm", "1", "--tol-length-mm", "1"]  # small fits: judged loosely
        for length in lengths:
            argv += ["--length", length]
        return armcal(*argv, cwd=folder)

    return run


def clean(folder: Path) -> None:
    for name in ("p.toml", "r.sqlite"):
        (folder / name).unlink(missing_ok=True)


@pytest.mark.parametrize("wrong", ["301", "309"])
def test_two_bars_that_disagree_are_refused_naming_the_wrong_one(folder, solve, wrong):
    clean(folder)
    done = solve(folder, "abc.csv", "A-B=300", f"C-B={wrong}")
    assert done.returncode == 2, done.stderr[-2000:]
    assert "length references that cannot all be right" in done.stderr
    assert f"C-B = {wrong} mm (off by " in done.stderr and "Traceback" not in done.stderr
    assert not (folder / "p.toml").exists() and not (folder / "p.report").exists()


def test_two_bars_that_agree_are_written(folder, solve):
    clean(folder)
    done = solve(folder, "abc.csv", "A-B=300", "C-B=300")
    assert done.returncode == 0, done.stderr[-2000:]
    assert read_parameter_file(folder / "p.toml").identification["length_references_mm"] == {
        "A-B": 300.0,
        "C-B": 300.0,
    }


def test_a_seat_recorded_on_another_arm_is_refused_naming_it(folder, solve):
    clean(folder)
    done = solve(folder, "mixed.csv", "A-B=300")
    assert done.returncode == 2, done.stderr[-2000:]
    assert "seat C does not fit the others" in done.stderr
    assert "recapture seat C; nothing written" in done.stderr
    assert not (folder / "p.toml").exists()


def test_a_verification_on_the_fits_own_poses_is_not_independent(folder, solve, armcal):
    clean(folder)
    assert solve(folder, "abc.csv", "A-B=300").returncode == 0
    before = (folder / "p.toml").read_bytes()
    done = armcal("verify", "--params", "p.toml", "--poses", "abc.csv", "--db", "r.sqlite",
                  cwd=folder)  # fmt: skip
    assert done.returncode == 2, done.stderr[-2000:]
    assert "not independent: these are the very poses p.toml was fitted from" in done.stderr
    assert "PASSED" not in done.stdout + done.stderr
    assert (folder / "p.toml").read_bytes() == before
