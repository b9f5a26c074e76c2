"""Issue 18's hostile inputs, second round, through the real command line: each ends with a
message and its documented exit status, no traceback, and the folder's files as they were when
the status is not 0 (the helpers of ``test_hostile_inputs``)."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from child_helpers import start_armcal
from encoder_helpers import ctrl_c_as_in_a_terminal
from test_hostile_inputs import GOOD_JOURNAL, refused, snapshot, tiny_mount
from test_hostile_inputs import work as hostile_work

from armcal import cli
from armcal.base import exit_status, termination
from armcal.records import SCHEMA_VERSION, Records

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
@pytest.mark.parametrize("command", ["fk", "verify", "tui"])
def test_an_identification_that_is_not_a_table_is_refused(work, capsys, value, command):
    text = (work / "params.toml").read_text().replace("[identification]", "[identification_old]")
    (work / "params.toml").write_text(f"identification = {value}\n" + text)
    argv = {
        "fk": ["fk", "--params", str(work / "params.toml"), "--poses", str(work / "poses.csv")],
        "verify": verify_argv(work),
        "tui": ["tui", "--simulate", "--params", str(work / "params.toml")],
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
    err = refused(argv, capsys, work)  # the input limit (issue 25), before the journal's checks
    assert "more than 100 digits in a number" in err and len(err) < 600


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


def refused_before_the_capture(folder: Path, argv: list[str]) -> str:
    """Run ``armcal argv`` as the program; assert exit 2, no traceback, nothing in ``folder``;
    return stderr."""
    command = [sys.executable, "-m", "armcal", *argv]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert list(folder.iterdir()) == []
    return done.stderr


def test_a_bar_naming_a_seat_not_captured_is_refused_before_the_capture(tmp_path):
    argv = ["calibrate", "--simulate", "--seats", "A,B", "--length", "A-C=300"]
    err = refused_before_the_capture(tmp_path, [*argv, "--out", str(tmp_path / "p.toml")])
    assert "names seat C" in err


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


@pytest.mark.usefixtures("light_report")  # the subject: the figures printed, not the report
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


# --- all outputs or none (item 3) ---------------------------------------------------------------

LOOSE = ["--tol-point-mm", "1", "--tol-length-mm", "1"]  # a small fit: judged loosely here


def test_the_parameter_file_as_the_records_database_is_refused(work, capsys):
    db = work / "rec.sqlite"
    assert cli.main(solve(work, *LOOSE, "--out", str(work / "first.toml"), "--db", str(db))) == 0
    capsys.readouterr()
    err = refused(solve(work, "--out", str(db), "--db", str(db)), capsys, work)
    assert f"--out {db} is also the records database --db {db}" in err  # claimed (issue 25)
    assert cli.main(["history", "--db", str(db)]) == 0
    assert "calibration" in capsys.readouterr().out


@pytest.mark.parametrize(
    "report", ["same", "under", "holds db", "dangling", "loop", "name_max", "path_max"]
)
def test_a_report_folder_that_cannot_be_is_refused_before_any_file(work, capsys, report):
    out, db = work / "new.toml", work / "r.sqlite"
    folder = {
        "same": out,
        "under": out / "r",
        "holds db": work,
        "dangling": work / "gone",
        "loop": work / "loop",
        "name_max": work / ("r" * 300),
        "path_max": work / ("r/" * 2100),
    }[report]
    if report == "dangling":
        os.symlink(work / "nowhere", folder)
    if report == "loop":
        os.symlink(folder, folder)
    argv = solve(work, "--out", str(out), "--db", str(db), "--report", str(folder))
    err = refused(argv, capsys, work)
    assert "report folder" in err and len(err) < 800


def test_a_records_folder_that_does_not_exist_is_refused_and_not_made(work, capsys, monkeypatch):
    missing = work / "nope" / "deeper" / "r.sqlite"
    argv = solve(work, "--out", str(work / "new.toml"))
    assert "no folder" in refused([*argv, "--db", str(missing)], capsys, work)
    monkeypatch.setenv("ARMCAL_DB", str(missing))
    assert "no folder" in refused(argv, capsys, work)


def test_a_read_only_records_database_is_refused_before_the_work(work, capsys):
    with tiny_mount(work / "ro", "size=512k"):
        db = work / "ro" / "r.sqlite"
        Records(db).close()
        subprocess.run(["mount", "-o", "remount,ro", str(work / "ro")], check=True)
        err = refused(solve(work, "--out", str(work / "new.toml"), "--db", str(db)), capsys, work)
    assert f"records database {db}" in err


def _damage(db: Path, damage: str) -> None:
    if damage == "corrupt":
        first = Records(db)
        first.close()
        size = db.stat().st_size
        with db.open("r+b") as f:  # pages past the header overwritten: found by quick_check
            f.seek(4096)
            f.write(b"\xff" * max(size - 4096, 4096))
        return
    with contextlib.closing(sqlite3.connect(db)) as con:
        if damage == "no column":
            con.execute("CREATE TABLE records (id INTEGER PRIMARY KEY, kind TEXT)")
            con.execute("CREATE TABLE parameters (record INTEGER, name TEXT)")
            con.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        else:
            con.execute("CREATE TABLE other (x)")
        con.commit()


@pytest.mark.parametrize("damage", ["corrupt", "no column", "another tool"])
def test_a_records_database_that_is_not_ours_is_refused_before_the_work(work, capsys, damage):
    db = work / "r.sqlite"
    _damage(db, damage)
    err = refused(solve(work, "--out", str(work / "new.toml"), "--db", str(db)), capsys, work)
    assert f"records database {db}" in err and "--db" in err
    assert "validation iteration" not in err and "training poses" not in err  # before the work
    assert f"records database {db}" in refused(["history", "--db", str(db)], capsys, work)


@pytest.mark.parametrize("damage", ["no column", "another tool"])
def test_a_postgresql_database_that_is_not_ours_is_refused(work, capsys, postgres_server, damage):
    url = postgres_server()
    import psycopg

    with psycopg.connect(url, autocommit=True) as con:
        if damage == "no column":
            Records(url).close()
            con.execute("ALTER TABLE records DROP COLUMN operator CASCADE")
        else:
            con.execute("CREATE TABLE records (x INTEGER)")
    err = refused(solve(work, "--out", str(work / "new.toml"), "--db", url), capsys, work)
    assert "records database postgresql://" in err
    assert ("lacks operator" if damage == "no column" else "another tool") in err


def test_a_full_disk_under_the_report_leaves_every_old_file(work, capsys):
    """Found before the work since issue 25 (free space with a margin), not at the write."""
    with tiny_mount(work / "full", "size=256k"):
        out = work / "full" / "p.toml"
        out.write_text((work / "params.toml").read_text())
        with contextlib.suppress(OSError):
            (work / "full" / "filler").write_bytes(b"x" * 1_000_000)
        before = snapshot(work)
        code = cli.main(solve(work, *LOOSE, "--out", str(out), "--db", str(work / "r.sqlite")))
        err = capsys.readouterr().err
        assert code == exit_status.BAD_INPUT and "not enough free space for the report" in err, err
        assert "Traceback" not in err and "training poses" not in err
        after = {k: v for k, v in snapshot(work).items() if k != "r.sqlite"}  # made, not replaced
        assert after == {k: v for k, v in before.items() if k != "r.sqlite"}


def _fill(folder: Path, leave_kib: int) -> None:
    """Fill the tmpfs at ``folder`` in 4 KiB files, then free ``leave_kib``."""
    fillers = []
    with contextlib.suppress(OSError):
        while True:
            fillers.append(folder / f"filler{len(fillers)}")
            fillers[-1].write_bytes(b"x" * 4096)
    for filler in fillers[-1 - leave_kib // 4 :]:
        filler.unlink(missing_ok=True)


@pytest.mark.parametrize("leave_kib", [0, 48])
def test_a_full_disk_under_the_records_database(work, capsys, leave_kib):
    """Full: refused before the work (it cannot even be opened); 48 KiB left, enough to open it
    but not for a record with a margin: refused before the work too (issue 25; it was exit 4,
    after the parameter file)."""
    with tiny_mount(work / "full", "size=512k"):
        db = work / "full" / "r.sqlite"
        Records(db).close()
        _fill(work / "full", leave_kib)
        out = work / "new.toml"
        code = cli.main(solve(work, *LOOSE, "--out", str(out), "--db", str(db)))
        err = capsys.readouterr().err
    assert "Traceback" not in err
    assert code == exit_status.BAD_INPUT and f"records database {db}" in err, err
    assert "training poses" not in err and not out.exists()
    if leave_kib:
        assert "not enough free space for the records database" in err


def test_simulate_poses_with_its_truth_on_a_full_disk_writes_no_pose_file(work, capsys):
    with tiny_mount(work / "full", "size=16k"):
        with contextlib.suppress(OSError):
            (work / "full" / "filler").write_bytes(b"x" * 1_000_000)
        argv = ["simulate-poses", "--seats", "A,B", "--poses-per-seat", "5"]
        argv += ["--out", str(work / "sim.csv"), "--truth", str(work / "full" / "t.toml")]
        assert "the disk is full" in refused(argv, capsys, work)


#: A job whose ``where`` sends its own process ``sig`` (then goes on), run as the program is.
SIGNALLED_JOB = """
import os, sys
from armcal import cli
module_name, where, sig = sys.argv[1], sys.argv[2], int(sys.argv[3])
module = sys.modules[module_name] if module_name in sys.modules else __import__(
    module_name, fromlist=["_"])
real = getattr(module, where)
def signalled(*args):
    os.kill(os.getpid(), sig)
    return real(*args)
setattr(module, where, signalled)
sys.exit(cli.main(sys.argv[4:]))
"""


@pytest.mark.parametrize("where", ["render_report", "atomic_write_all"])
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_while_the_report_is_made_leaves_all_old_and_at_the_commit_all_new(
    work, capsys, where, sig
):
    """While the report is rendered: the old files, every one; once the commit has begun:
    everything new. Either way exit 130 or 143, no traceback (a SIGTERM inside matplotlib was
    a ValueError, one inside a weakref callback was swallowed and the job wrote everything).
    The signalled job runs in a process of its own: a signal sent to the test's own process
    came, now and then, to the next test of the same pytest worker."""
    argv = solve(work, *LOOSE, "--out", str(work / "p.toml"), "--db", str(work / "r.sqlite"))
    assert cli.main(argv) == 0
    capsys.readouterr()
    before = snapshot(work)
    name = "armcal.report.writer" if where == "render_report" else "armcal.api.finish"
    done = subprocess.run(
        [sys.executable, "-c", SIGNALLED_JOB, name, where, str(int(sig)), *argv],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=ctrl_c_as_in_a_terminal,
    )
    assert done.returncode == (
        exit_status.TERMINATED if sig == signal.SIGTERM else exit_status.INTERRUPTED
    ), done.stderr
    assert "Traceback" not in done.stderr
    after = snapshot(work)
    if where == "render_report":
        assert after == before
    else:
        assert after["p.toml"] != before["p.toml"] and "p.toml.bak" in after
        assert len(list((work / "p.reports").iterdir())) == 2
        with Records(work / "r.sqlite") as records:
            assert len(records.list()) == 2


def test_signals_are_held_back_until_the_outputs_are_committed():
    committed = []
    with pytest.raises(KeyboardInterrupt), termination.signals_held():
        os.kill(os.getpid(), signal.SIGINT)
        committed.append("all")  # not interrupted: the signal waits for the block's end
    assert committed == ["all"]


@pytest.mark.usefixtures("light_report")  # the subject: the comparison said, not the report
def test_a_scale_held_fit_and_a_scale_identified_one_are_not_called_a_change(work, capsys):
    db = str(work / "r.sqlite")
    held = ["solve", str(work / "poses.csv"), *SOLVE, *LOOSE, "--db", db]
    assert cli.main([*held, "--out", str(work / "a.toml")]) == 0
    assert cli.main(solve(work, *LOOSE, "--out", str(work / "b.toml"), "--db", db)) == 0
    out = capsys.readouterr().out
    assert "arm has changed" not in out
    assert "the previous calibration held the scale (no length reference)" in out
    assert cli.main(["history", "--db", db, "--compare", "2", "1"]) == 0
    out = capsys.readouterr().out
    assert "arm has changed" not in out and "moved" not in out
    assert "this calibration held the scale" in out


def test_a_seat_radius_that_makes_the_capture_impossible_is_refused(tmp_path):
    argv = ["acquire", "--simulate", "--seat-radius-mm", "0.5", "--poses-per-seat", "3"]
    err = refused_before_the_capture(tmp_path, [*argv, "--journal", str(tmp_path / "j.json")])
    assert "seat_radius_mm must be a number in (10, 2000]: 0.5" in err
    assert "files a seat's poses under another" in err
