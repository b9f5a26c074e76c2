"""A calibration that fails its tolerances is one on the command line: it never replaces a
passing parameter file unless ``--write-failed`` (it is written beside it), it is recorded with
its figures and which file it wrote, and its report is titled as a failed calibration's."""

from __future__ import annotations

import json

import pytest

from armcal.calib.posefile import write_poses
from armcal.cli import main
from armcal.sim_fixtures.arm import simulate_capture

# the report's plots and PDF are not this file's subject (conftest.light_report); its title is
# in report.html, which is rendered as ever
pytestmark = pytest.mark.usefixtures("light_report")

TIGHT = ["--tol-point-mm", "0.0001", "--tol-length-mm", "0.0001"]
# The first solve must pass: 60 poses without a bar predict a worst point of about 42 um as a
# 95 % upper bound (issue 26), over the 25 um default, so it is judged against 60 um.
LOOSE = ["--tol-point-mm", "0.06", "--tol-length-mm", "0.06"]


@pytest.fixture(scope="module")
def poses(tmp_path_factory, profile):
    path = tmp_path_factory.mktemp("failed") / "poses.csv"
    write_poses(path, simulate_capture(profile, seats=["A", "B"], n_per_seat=30, seed=4).data)
    return path


def solve(poses, out, *extra):
    return main(["solve", str(poses), "--algo", "lm", "--out", str(out), *extra])


def history(capsys):
    capsys.readouterr()
    assert main(["history", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_failing_result_is_written_beside_a_passing_file_and_recorded(tmp_path, poses, capsys):
    out = tmp_path / "params.toml"
    assert solve(poses, out, *LOOSE) == 0
    passing = out.read_bytes()
    assert solve(poses, out, *TIGHT) == 1
    said = capsys.readouterr().out
    assert out.read_bytes() == passing  # the passing file stays in place
    beside = tmp_path / "params.failed.toml"
    assert beside.exists()
    assert f"kept {out.absolute()} as it was; wrote {beside.absolute()}" in said
    assert "do not load it into the controller" in said and "--write-failed" in said
    first, failed = history(capsys)
    assert (first["passed"], failed["passed"]) == (True, False)
    assert failed["figures"]["parameter_file_written"] is True
    assert failed["files"]["parameter_file"] == str(beside.absolute())
    assert failed["figures"]["failed"] and failed["figures"]["figures_um"]
    (folder,) = [p for p in (tmp_path / "params.reports").iterdir() if p.name.endswith("-2")] or [
        sorted((tmp_path / "params.reports").iterdir())[-1]
    ]
    html = (folder / "report.html").read_text()
    assert "<h1>Failed calibration report</h1>" in html and "Calibration certificate" not in html


def test_write_failed_replaces_the_passing_file(tmp_path, poses, capsys):
    out = tmp_path / "params.toml"
    assert solve(poses, out, *LOOSE) == 0
    passing, passing_inode = out.read_bytes(), out.stat().st_ino
    assert solve(poses, out, *TIGHT, "--write-failed") == 1
    # written anew (atomically: a new file in its place); its bytes may equal the passing
    # file's, which holds the same fit and its date to the second
    assert out.stat().st_ino != passing_inode
    assert (tmp_path / "params.toml.bak").read_bytes() == passing
    assert not (tmp_path / "params.failed.toml").exists()
    # a failing file is no passing one: the next failing result replaces it
    assert solve(poses, out, *TIGHT) == 1
    assert not (tmp_path / "params.failed.toml").exists()
