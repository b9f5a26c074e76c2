"""Sessions fresh or explicitly resumed: a rerun of a finished calibration never identifies the
first run's poses silently; --new-session captures its own (the old journal archived), and
--reidentify identifies the same poses again, recorded as such; another arm's encoders cannot
resume a session."""

from __future__ import annotations

import json

import pytest
from encoder_helpers import no_leaks  # noqa: F401 - autouse
from tui_helpers import captured_journal

from armcal import cli
from armcal.acquisition.journal import read_journal

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")

FAST = ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--sim-transit-s", "0.4", "--hold-s", "0.1"]


def _calibrate(tmp_path, *extra: str) -> int:
    argv = ["calibrate", "--simulate", *FAST, "--seats", "A,B", "--poses-per-seat", "14"]
    argv += ["--length", "A-B=300", "--algo", "lm", "--out", str(tmp_path / "p.toml")]
    argv += ["--holdout", "0"]  # the fewest poses a calibration takes: sessions are the point
    argv += ["--tol-point-mm", "1", "--tol-length-mm", "1"]  # a small fit: judged loosely here
    return cli.main([*argv, *extra])


def _records(capsys) -> list[dict]:
    capsys.readouterr()
    assert cli.main(["history", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_rerun_of_a_finished_calibration_is_refused_or_explicit(tmp_path, capsys):
    journal = tmp_path / "p.journal.json"
    assert _calibrate(tmp_path) == 0
    first = journal.read_bytes()
    capsys.readouterr()

    db = tmp_path / "other.sqlite"
    assert _calibrate(tmp_path, "--sim-seed", "4", "--db", str(db)) == 2  # nothing reused
    err = capsys.readouterr().err
    assert "is finished (28 poses in A, B)" in err
    assert "--new-session" in err and "--reidentify" in err
    assert journal.read_bytes() == first and len(_records(capsys)) == 1
    assert not db.exists()  # refused: no empty database left behind

    assert _calibrate(tmp_path, "--reidentify", "--sim-seed", "4") == 0
    assert "identifying again the session of" in capsys.readouterr().err

    assert _calibrate(tmp_path, "--new-session", "--sim-seed", "4") == 0
    (archived,) = tmp_path.glob("p.journal.*Z.json")  # the first session, kept with its date
    assert archived.read_bytes() == first
    assert len(read_journal(journal).poses) == 28 and read_journal(journal).runs[0]

    records = _records(capsys)
    assert [r["session"] for r in records] == ["new", "reidentified", "new"]
    assert records[0]["data_sha256"] == records[1]["data_sha256"]  # the same poses, again
    assert records[2]["data_sha256"] != records[0]["data_sha256"]  # its own poses
    assert len({r["files"]["report"] for r in records}) == 3


def test_an_unfinished_session_resumes_and_says_so(tmp_path, capsys):
    journal = tmp_path / "s.json"
    argv = ["acquire", "--simulate", *FAST, "--seats", "A,B", "--journal", str(journal)]
    assert cli.main([*argv, "--poses-per-seat", "2"]) == 0
    capsys.readouterr()
    assert cli.main([*argv, "--poses-per-seat", "3"]) == 0  # asks for more: a resume
    started = read_journal(journal).started_utc
    assert f"resuming session of {started}: 4 poses in A, B" in capsys.readouterr().err


def test_a_resume_on_another_arms_encoders_is_refused(tmp_path, capsys):
    journal = tmp_path / "s.json"
    argv = ["acquire", "--simulate", *FAST, "--seats", "A,B", "--journal", str(journal)]
    assert cli.main([*argv, "--poses-per-seat", "2"]) == 0
    doc = json.loads(journal.read_text())
    assert doc["runs"][0]["encoder_serials"]  # the simulated nodes say theirs
    doc["runs"][0]["encoder_serials"] = [1, 2, 3, 4, 5, 6]  # as another arm's session
    journal.write_text(json.dumps(doc))
    capsys.readouterr()
    assert cli.main([*argv, "--poses-per-seat", "3"]) == 2
    assert "another arm" in capsys.readouterr().err
    assert len(read_journal(journal).poses) == 4


def test_reidentify_needs_a_session(tmp_path, capsys):
    assert _calibrate(tmp_path, "--reidentify") == 2
    assert "p.journal.json" in capsys.readouterr().err


def test_a_new_session_refused_before_it_began_keeps_the_old_journal(tmp_path, profile, capsys):
    """The plan is decided before the simulator starts, the journal archived only as the capture
    begins: a run refused in between (the simulated operator holds still too briefly) leaves
    the finished session where it was (it was archived by the check before)."""
    journal = tmp_path / "p.journal.json"
    captured_journal(journal, profile, 14, seats=("A", "B"))
    before = journal.read_bytes()
    assert _calibrate(tmp_path, "--new-session", "--sim-hold-s", "0.05") == 2
    assert "the simulated operator holds still 0.05 s" in capsys.readouterr().err
    assert journal.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["p.journal.json"]
