"""Issue 18's hostile inputs, second round, through the real command line: each ends with a
message and its documented exit status, no traceback, and the folder's files as they were when
the status is not 0 (the helpers of ``test_hostile_inputs``)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from child_helpers import start_armcal
from test_hostile_inputs import GOOD_JOURNAL, refused
from test_hostile_inputs import work as hostile_work

from armcal import cli
from armcal.base import exit_status

SOLVE = ["--algo", "lm", "--holdout", "0"]


@pytest.fixture()
def work(tmp_path: Path) -> Path:
    """The folder of ``test_hostile_inputs``: a good pose file, parameter file and profile."""
    return hostile_work.__wrapped__(tmp_path)


def verify_argv(work: Path, *extra: str) -> list[str]:
    """A verify of ``work``'s files; its records database beside ``work``: the records open
    before the work (issue 16) and are made then, so a refusal would seem to write one."""
    params, poses = (str(work / name) for name in ("params.toml", "poses.csv"))
    db = str(work.parent / f"{work.name}-records.sqlite")
    return ["verify", "--params", params, "--poses", poses, "--db", db, *extra]


def solve(work: Path, *extra: str) -> list[str]:
    return ["solve", str(work / "poses.csv"), *SOLVE, "--length", "A-B=300", *extra]


@pytest.mark.parametrize("value", ["5", '"fitted"', "[1, 2]"])
@pytest.mark.parametrize("command", ["fk", "verify"])
def test_an_identification_that_is_not_a_table_is_refused(work, capsys, value, command):
    text = (work / "params.toml").read_text().replace("[identification]", "[identification_old]")
    (work / "params.toml").write_text(f"identification = {value}\n" + text)
    argv = {
        "fk": ["fk", "--params", str(work / "params.toml"), "--poses", str(work / "poses.csv")],
        "verify": verify_argv(work),
    }[command]
    err = refused(argv, capsys, work)
    assert "[identification] must be a table" in err


@pytest.mark.parametrize("name", ["", "   ", "arm\\nB", "arm\\u0007"])
def test_an_arm_name_empty_or_with_control_characters_is_refused(work, capsys, name):
    text = (work / "params.toml").read_text()
    start = text.index("[arm]")
    end = text.index("\n", text.index("name", start))
    (work / "params.toml").write_text(text[:start] + f'[arm]\nname = "{name}"' + text[end:])
    argv = ["fk", "--params", str(work / "params.toml"), "--poses", str(work / "poses.csv")]
    assert "empty, or holds control characters" in refused(argv, capsys, work)


@pytest.mark.parametrize(
    "place",
    [
        ("poses", 0, "readings_deg", 2),
        ("poses", 0, "timestamp_s"),
        ("settings", "hold_s"),
        ("poses", 0, "stillness", "samples"),
        ("settings", "poses_per_seat"),
    ],
)
def test_a_401_digit_number_in_a_journal_is_refused(work, capsys, place):
    doc = json.loads(json.dumps(GOOD_JOURNAL))
    node = doc
    for key in place[:-1]:
        node = node[key]
    node[place[-1]] = 10**400
    (work / "j.json").write_text(json.dumps(doc))
    argv = verify_argv(work, "--fit-journal", str(work / "j.json"))
    err = refused(argv, capsys, work)
    key = place[-1] if isinstance(place[-1], str) else f"[{place[-1]}]"
    assert f"{key} must be" in err and len(err) < 600


def test_a_duplicate_key_or_a_format_version_not_an_integer_in_a_journal_is_refused(work, capsys):
    text = json.dumps(GOOD_JOURNAL)
    argv = verify_argv(work, "--fit-journal", str(work / "j.json"))
    (work / "j.json").write_text(text[:-1] + ', "poses": []}')
    assert "key 'poses' given twice" in refused(argv, capsys, work)
    for version in ("true", "1.0"):
        bad = text.replace('"format_version": 1', f'"format_version": {version}')
        (work / "j.json").write_text(bad)
        assert "format_version" in refused(argv, capsys, work)


def test_history_compare_of_an_id_beyond_sqlite_is_refused(work, capsys):
    argv = ["history", "--db", str(work / "r.sqlite"), "--compare", "1", "9" * 23]
    assert "is not in 1.." in refused(argv, capsys, work)


def test_a_bar_naming_a_seat_not_captured_is_refused_before_the_capture(tmp_path):
    argv = ["calibrate", "--simulate", "--seats", "A,B", "--length", "A-C=300"]
    command = [sys.executable, "-m", "armcal", *argv, "--out", str(tmp_path / "p.toml")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert "names seat C" in done.stderr
    assert list(tmp_path.iterdir()) == []


FAST = ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--sim-transit-s", "0.4", "--hold-s", "0.1"]


def test_events_into_a_pipe_closed_early_end_quietly_with_status_141(tmp_path):
    argv = ["acquire", "--simulate", *FAST, "--poses-per-seat", "3", "--events", "json"]
    line = " ".join([sys.executable, "-m", "armcal", *argv, "--journal", str(tmp_path / "j.json")])
    done = subprocess.run(
        ["bash", "-c", f"{line} | head -1 >/dev/null; exit ${{PIPESTATUS[0]}}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == exit_status.STDOUT_CLOSED, done.stderr[-2000:]
    assert "Error" not in done.stderr and "Traceback" not in done.stderr, done.stderr[-2000:]


def test_sigterm_after_the_end_event_keeps_the_status_decided(tmp_path):
    argv = ["acquire", "--simulate", *FAST, "--poses-per-seat", "2", "--events", "json"]
    child = start_armcal([*argv, "--journal", str(tmp_path / "j.json")])
    assert child.stdout is not None
    for line in child.stdout:
        if json.loads(line)["event"] == "end":
            child.send_signal(signal.SIGTERM)
            break
    child.communicate(timeout=60)
    assert child.returncode == exit_status.DONE


@pytest.mark.parametrize("tol", ["nan", "inf", "-inf", "1e9"])
def test_a_profile_tolerance_that_is_not_finite_is_refused(work, capsys, tol):
    text = (work / "arm.toml").read_text().replace("[arm]\n", f"[arm]\ntol_point_mm = {tol}\n", 1)
    (work / "arm.toml").write_text(text)
    argv = ["fk", "--profile", str(work / "arm.toml"), "--poses", str(work / "poses.csv")]
    assert "tol_point_mm must be a positive number" in refused(argv, capsys, work)


def test_a_seat_label_with_a_newline_is_refused(work, capsys):
    text = (work / "poses.csv").read_text().splitlines()
    text[1] = text[1].rsplit(",", 1)[0] + ',"A\nB"'
    (work / "poses.csv").write_text("\n".join(text) + "\n")
    err = refused(["solve", str(work / "poses.csv"), "--out", str(work / "n.toml")], capsys, work)
    assert "holds control characters" in err


def test_no_negative_zero_is_printed_as_a_figure(work, capsys):
    argv = solve(work, "--out", str(work / "n.toml"), "--db", str(work / "r.sqlite"))
    argv += ["--tol-point-mm", "1", "--tol-length-mm", "1"]  # a small fit: judged loosely here
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "-0.00" not in out and "nan" not in out and " inf" not in out
    assert "length A-B: error" in out


def test_a_pose_file_with_cr_line_ends_is_read(work, capsys):
    text = (work / "poses.csv").read_text()
    (work / "poses.csv").write_bytes(text.replace("\n", "\r").encode())
    argv = ["fk", "--poses", str(work / "poses.csv")]
    assert cli.main(argv) == 0
    assert len(capsys.readouterr().out.splitlines()) == len(text.splitlines())


def test_a_reading_just_beyond_360_is_named_at_its_precision(work, capsys):
    lines = (work / "poses.csv").read_text().splitlines()
    lines[1] = "360.0000001," + lines[1].split(",", 1)[1]
    (work / "poses.csv").write_text("\n".join(lines) + "\n")
    argv = ["fk", "--poses", str(work / "poses.csv")]
    assert "360.0000001 degrees is not a reading" in refused(argv, capsys, work)


def test_a_long_simulate_poses_says_its_progress(tmp_path):
    argv = ["simulate-poses", "--seats", "A,B", "--poses-per-seat", "1000"]
    command = [sys.executable, "-m", "armcal", *argv, "--out", str(tmp_path / "p.csv")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "seat A: 1000 poses (1 of 2 seats, " in done.stderr
    assert "seat B: 1000 poses (2 of 2 seats, " in done.stderr
