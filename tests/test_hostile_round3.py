"""Issue 25's hostile inputs, third round, through the real command line: names that cannot
inject, inputs that cannot exhaust, secrets never echoed, repeated data that cannot buy a PASS,
streams, locales and signals that end a run cleanly. Each failed on the code before its fix."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from child_helpers import start_armcal
from test_hostile_inputs import GOOD_JOURNAL, profile_with, put, refused, snapshot
from test_hostile_inputs import work as hostile_work

from armcal import cli
from armcal.base import exit_status

SOLVE = ["--algo", "lm", "--holdout", "0"]
SECRET = "S3CRETpw"


@pytest.fixture()
def work(tmp_path: Path) -> Path:
    """The folder of ``test_hostile_inputs``: a good pose file, parameter file and profile."""
    return hostile_work.__wrapped__(tmp_path)


def solve(work: Path, *extra: str) -> list[str]:
    return ["solve", str(work / "poses.csv"), *SOLVE, "--length", "A-B=300", *extra]


def run_child(argv: list[str], **kwargs) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "armcal", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        **kwargs,
    )


# --- 1. outputs and locks ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            [
                "simulate-poses",
                "--seats",
                "A,B",
                "--poses-per-seat",
                "5",
                "--out",
                "q.csv",
                "--truth",
                "q.csv.lock",
            ],
            "--truth q.csv.lock is named like the run lock armcal keeps beside --out q.csv",
        ),
        (
            ["acquire", "--simulate", "--journal", "jj.json", "--out", "jj.json.lock"],
            "--out jj.json.lock is named like the run lock armcal keeps beside --journal",
        ),
        (
            [
                "calibrate",
                "--simulate",
                "--out",
                "params.toml",
                "--poses-out",
                "params.toml.lock",
                "--db",
                "r.sqlite",
            ],
            "--poses-out params.toml.lock is named like the run lock",
        ),
        (
            ["solve", "poses.csv", "--out", "p.toml", "--db", "p.toml.bak.2"],
            "--db p.toml.bak.2 is named like a backup armcal keeps beside --out p.toml",
        ),
        (
            ["solve", "poses.csv", "--out", "r.sqlite-wal", "--db", "r.sqlite"],
            "--out r.sqlite-wal is named like SQLite's file armcal keeps beside --db r.sqlite",
        ),
        (
            ["fk", "--poses", "poses.csv", "--out", "q.csv", "--params", ".q.csv.123.abcd.tmp"],
            "named like a temporary file armcal keeps beside --out q.csv",
        ),
    ],
)
def test_a_file_named_like_an_outputs_lock_backup_or_temporary_is_refused(
    work, capsys, monkeypatch, argv, message
):
    monkeypatch.chdir(work)
    if "--params" in argv:
        put(work, ".q.csv.123.abcd.tmp", (work / "params.toml").read_text())
    assert message in refused(argv, capsys, work)


@pytest.mark.parametrize("option", ["--journal", "--poses-out"])
def test_the_records_database_as_journal_or_pose_file_is_refused_before_the_capture(
    work, capsys, monkeypatch, option
):
    """It used to run the whole capture first (the journal written), then exit 2."""
    monkeypatch.chdir(work)
    argv = ["calibrate", "--simulate", "--out", "params.toml", option, "n.sqlite"]
    err = refused([*argv, "--db", "n.sqlite"], capsys, work)
    assert f"{option} n.sqlite is also the records database --db n.sqlite" in err


# --- 2. escaping -------------------------------------------------------------------------------


def test_an_arm_name_cannot_inject_a_script_through_the_page_css(work, monkeypatch):
    name = "</style><script>alert(3)</script><style> $\\frac{a}{b}$ [b]x[/] ( ) \\ =1"
    put(work, "arm.toml", profile_with('name = "table1"', f"name = '{name}'"))
    monkeypatch.chdir(work)
    argv = solve(work, "--profile", "arm.toml", "--out", "p.toml", "--db", "r.sqlite")
    assert cli.main([*argv, "--report", "rep"]) in (
        exit_status.DONE,
        exit_status.CALIBRATION_FAILED,
    )
    page = (work / "rep" / "report.html").read_text()
    assert "<script" not in page
    assert "\\3c /style\\3e \\3c script\\3e " in page  # the CSS string keeps the name
    # the PDF's metadata (WeasyPrint's Title, from <title>; armcal writes no other field) holds
    # the name as it is: HTML-escaped in the page, a PDF string in the file
    pdfinfo = shutil.which("pdfinfo")
    if pdfinfo is None:
        pytest.skip("no pdfinfo (poppler-utils, which scripts/setup installs)")
    info = subprocess.run(
        [pdfinfo, "-enc", "UTF-8", str(work / "rep" / "report.pdf")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    (title,) = [line for line in info.splitlines() if line.startswith("Title:")]
    assert title.endswith(f": {name}"), title
    assert not [line for line in info.splitlines() if line.startswith(("Author:", "Subject:"))]


def test_a_seat_name_with_mathtext_is_drawn_as_text(work, monkeypatch):
    """``$\\undefined$`` in a seat name made matplotlib fail the report (its mathtext)."""
    seat = "$\\nosuchcommand$"
    text = (work / "poses.csv").read_text().replace(",B\n", f",{seat}\n")
    put(work, "poses.csv", text)
    monkeypatch.chdir(work)
    argv = ["solve", "poses.csv", *SOLVE, "--out", "p.toml"]
    status = cli.main([*argv, "--db", "r.sqlite", "--report", "rep"])
    assert status in (exit_status.DONE, exit_status.CALIBRATION_FAILED)
    assert (work / "rep" / "report.html").exists()


@pytest.mark.parametrize("command", ["solve", "reverify"])
def test_an_operator_with_a_newline_is_refused(work, capsys, monkeypatch, command):
    """An option is typed by the user: a name with control characters is refused (reverify's
    put ``bob<ESC>[31m`` in the certificate and the record)."""
    monkeypatch.chdir(work)
    argv = (
        solve(work, "--out", "p.toml")
        if command == "solve"
        else ["reverify", "--simulate", "--params", "params.toml", "--no-record"]
    )
    for operator in ("bob\nFAIL", "bob\x1b[31m"):
        err = refused([*argv, "--operator", operator], capsys, work)
        assert "without control characters" in err


#: Control characters a name or path may carry to the terminal: an OSC retitling it, BEL, an SGR
#: colour, a CSI in C1, a right-to-left override; with Textual markup and a CR.
RAW_CONTROLS = "\x1b]0;PWNED\x07\x1b[31m\x9b\u202eRTL\r"
SHOWN_CONTROLS = "\\x1b]0;PWNED\\x07\\x1b[31m\\x9b\\u202eRTL\\r"
CONTROLS = set("\x1b\x07\x9b\u202e\r")


def test_control_characters_in_paths_reach_the_terminal_escaped(work):
    """A path is not refused for its characters; what armcal prints shows them escaped (it sent
    them raw: ``wrote 10 poses to q<ESC>]0;PWNED<BEL>...``)."""
    name = f"q{RAW_CONTROLS}.csv"
    argv = ["simulate-poses", "--seats", "A,B", "--poses-per-seat", "5", "--out", name]
    wrote = subprocess.run([sys.executable, "-m", "armcal", *argv], capture_output=True, cwd=work)
    missing = subprocess.run(  # bytes: text mode would read a raw CR as a newline
        [sys.executable, "-m", "armcal", "fk", "--poses", f"nosuch{RAW_CONTROLS}.csv"],
        capture_output=True,
        cwd=work,
    )
    assert wrote.returncode == 0 and missing.returncode == exit_status.BAD_INPUT
    assert (work / name).exists()
    for done in (wrote, missing):
        shown = (done.stdout + done.stderr).decode()
        assert not CONTROLS & set(shown), repr(shown)
        assert SHOWN_CONTROLS in shown
    assert f"to q{SHOWN_CONTROLS}.csv" in wrote.stdout.decode()


@pytest.mark.usefixtures("light_report")  # the subject: history's lines, not the report
def test_names_read_from_the_records_database_keep_history_on_its_lines(work, capsys, monkeypatch):
    """A database is shared and can be edited: its names are not refused but shown escaped, one
    record to a line (a newline in an arm name made a second, forged row)."""
    import sqlite3

    monkeypatch.chdir(work)
    assert cli.main(solve(work, "--out", "p.toml", "--db", "r.sqlite")) in (0, 1)
    with sqlite3.connect(work / "r.sqlite") as db:
        db.execute("UPDATE records SET arm = ?", (f"arm\n  99  forged{RAW_CONTROLS}",))
    capsys.readouterr()
    assert cli.main(["history", "--db", "r.sqlite"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and f"arm\\n  99  forged{SHOWN_CONTROLS}" in lines[1], lines
    assert not CONTROLS & set("".join(lines))


def test_markup_and_control_characters_show_literally_on_the_tui(work, monkeypatch):
    """A channel, journal or parameter file name went into the screens as Textual markup:
    ``[/]`` ended the app with a MarkupError, ``[@click=app.quit]`` made a link, and ESC went
    to the terminal raw."""
    import asyncio

    from armcal.commands import tui as tui_command
    from armcal.tui.app import ArmcalApp

    channel = f"[bold red]x[/] [/]{RAW_CONTROLS}end"
    out = "p[@click=app.quit]x[red].toml"  # a file name: no "/"
    shown = {}

    async def look(session):
        app = ArmcalApp(session)
        async with app.run_test() as pilot:
            for key, screen in (("l", "live"), ("i", "calibrate"), ("c", "capture")):
                await pilot.press(key)
                await pilot.pause()
                settings = app.screen.query_one("#settings").render().plain
                shown[screen] = " ".join(settings.split())  # wrapped whole, at spaces
            app.exit()

    monkeypatch.setattr(tui_command, "launch", lambda session: asyncio.run(look(session)))
    monkeypatch.chdir(work)
    argv = ["tui", "--transport", "can", "--interface", "virtual", "--channel", channel]
    cli.main([*argv, "--out", out, "--journal", f"j{RAW_CONTROLS}.json", "--db", "r.sqlite"])
    assert f"encoders can [bold red]x[/] [/]{SHOWN_CONTROLS}end" in shown["live"]
    assert f"writes {out}" in shown["calibrate"]
    assert f"journal j{SHOWN_CONTROLS}.json" in shown["capture"]
    assert not CONTROLS & set("".join(shown.values()))


@pytest.mark.usefixtures("light_report")  # the pose file is the subject, not the report
def test_a_seat_that_looks_like_a_formula_is_text_in_a_written_pose_file(work, capsys, monkeypatch):
    """A pose file's seat cell beginning with = + - @ is written with a leading ' (a spreadsheet
    ran ``=HYPERLINK(...)``), and armcal reads it back exactly: the same data_sha256."""
    import numpy as np

    from armcal.calib.posedata import PoseData
    from armcal.calib.posefile import read_poses, write_poses

    data = read_poses(work / "poses.csv")
    names = {"A": '=HYPERLINK("http://x")', "B": "'=B"}  # the second: a quote of its own
    hostile = PoseData(data.readings_deg, np.array([names[s] for s in data.seats]))
    write_poses(work / "hostile.csv", hostile)
    cells = [line.rsplit(",", 1)[1] for line in (work / "hostile.csv").read_text().splitlines()]
    assert set(cells[1:]) == {'"\'=HYPERLINK(""http://x"")"', "''=B"}
    monkeypatch.chdir(work)
    capsys.readouterr()
    status = cli.main(["solve", "hostile.csv", *SOLVE, "--out", "p.toml", "--json"])
    out, err = capsys.readouterr()
    assert status in (exit_status.DONE, exit_status.CALIBRATION_FAILED), err
    assert json.loads(out)["data_sha256"] == hostile.digest()


def test_a_verification_seat_with_mathtext_is_drawn_as_text(work, capsys, monkeypatch):
    """The verification plot's labels (``seat $\\nosuchcommand$ largest deviation``) went to
    matplotlib unescaped: its mathtext failed the report."""
    seat = "$\\nosuchcommand$"
    put(work, "poses.csv", (work / "poses.csv").read_text().replace(",B\n", f",{seat}\n"))
    monkeypatch.chdir(work)
    argv = ["verify", "--params", "params.toml", "--poses", "poses.csv", "--seats", f"A,{seat}"]
    status = cli.main([*argv, "--db", "r.sqlite", "--report", "rep"])
    assert status in (exit_status.DONE, exit_status.CALIBRATION_FAILED), capsys.readouterr().err
    assert (work / "rep" / "verification.png").exists()


# --- 3. input limits ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "text", "limit"),
    [
        ("params.toml", "k" + ".k" * 100_000 + " = 1\n", "more than 16 dotted-key parts"),
        ("params.toml", "x = " + "[" * 200 + "]" * 200 + "\n", "more than 32 levels of nesting"),
        ("params.toml", f'"{"k" * 5000}" = 1\n', "more than 256 key characters"),
        ("params.toml", f'x = "{"s" * 70_000}"\n', "more than 65536 string characters"),
        ("params.toml", "x = " + "7" * 4300 + "\n", "more than 100 digits in a number"),
        ("params.toml", "x = 1\n" * 1_000_000, "over armcal's input limit of 4194304 bytes"),
    ],
)
def test_a_parameter_file_over_a_limit_is_refused_quickly_without_its_value(
    work, capsys, name, text, limit
):
    """One key of 100,000 dotted parts (200 KB) grew verify to 24 GB before it was killed."""
    path = put(work, name, text)
    argv = ["fk", "--params", path, "--poses", str(work / "poses.csv")]
    err = refused(argv, capsys, work)
    assert limit in err
    assert len(err) < 400  # the huge value is not echoed


def test_a_journal_with_a_4300_digit_number_is_refused_without_it(work, capsys):
    text = json.dumps(GOOD_JOURNAL).replace(
        '"poses_per_seat": ', '"poses_per_seat": ' + "9" * 4300, 1
    )
    path = put(work, "j.json", text)
    err = refused(["acquire", "--simulate", "--journal", path], capsys, work)
    assert "more than 100 digits in a number" in err and "9" * 101 not in err


def test_a_pose_file_with_a_long_number_is_refused_without_it(work, capsys):
    header = "theta1,theta2,theta3,theta4,theta5,theta6\n"
    path = put(work, "q.csv", header + "1" * 4300 + ",2,3,4,5,6\n")
    err = refused(["fk", "--poses", path], capsys, work)
    assert "more than 100 digits" in err and "1" * 101 not in err


# --- 4. secrets --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "url",
    [
        f"postgresql://bob@127.0.0.1:1/x?password={SECRET}",
        f"postgresql://bob:{SECRET}@127.0.0.1:1/x",
        f"postgresql://bob:{SECRET}@[::1/x",
        f"postgresql://bob:{SECRET}@127.0.0.1:port/x",
    ],
)
@pytest.mark.parametrize("command", ["solve", "history"])
def test_a_database_password_is_never_shown(work, capsys, monkeypatch, url, command):
    monkeypatch.chdir(work)
    argv = solve(work, "--out", "p.toml") if command == "solve" else ["history"]
    err = refused([*argv, "--db", url], capsys, work)
    assert SECRET not in err and "records database postgresql://" in err


def test_a_database_password_is_in_no_output_of_a_recorded_job(
    work, postgres_server, capfd, monkeypatch
):
    """With a server that takes the URL (the suite's trusts every connection), the job's
    messages, ``--json``, report and record, and ``history``, hold the URL without its
    password (in this process: every byte written to its stdout and stderr, capfd)."""
    url = postgres_server().replace("armcal@", f"armcal:{SECRET}@", 1) + f"?password={SECRET}"
    argv = solve(work, "--out", "p.toml", "--report", "rep", "--db", url)
    monkeypatch.chdir(work)
    done = []
    for each in (
        argv,
        [*argv, "--json"],
        ["history", "--db", url],
        ["history", "--db", url, "--json"],
    ):
        capfd.readouterr()
        status = cli.main(each)
        done.append((status, *capfd.readouterr()))
    assert done[0][0] in (exit_status.DONE, exit_status.CALIBRATION_FAILED), done[0]
    assert done[2][0] == 0 and "calibration" in done[2][1]
    for _, out, err in done:
        assert SECRET not in out + err
    for path in work.rglob("*"):
        assert not path.is_file() or SECRET.encode() not in path.read_bytes(), path


# --- 6. streams and locale ---------------------------------------------------------------------


@pytest.mark.parametrize("command", ["solve", "history"])
def test_a_full_stdout_is_a_closed_pipe_not_a_traceback(work, command):
    argv = solve(work, "--out", "p.toml") if command == "solve" else ["history"]
    with open("/dev/full", "w") as full:
        done = subprocess.run(
            [sys.executable, "-m", "armcal", *argv, "--db", str(work / "r.sqlite")],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
            cwd=work,
        )
    assert done.returncode == exit_status.STDOUT_CLOSED, done.stderr
    assert "Traceback" not in done.stderr
    if command == "solve":  # committed before stdout failed: all of it
        assert (work / "p.toml").exists() and (work / "r.sqlite").exists()


def test_a_full_stderr_does_not_stop_the_job(work):
    with open("/dev/full", "w") as full:
        done = subprocess.run(
            [sys.executable, "-m", "armcal", *solve(work, "--out", "p.toml", "--db", "r.sqlite")],
            stdout=subprocess.PIPE,
            stderr=full,
            text=True,
            timeout=120,
            cwd=work,
        )
    assert done.returncode in (exit_status.DONE, exit_status.CALIBRATION_FAILED)
    assert "wrote" in done.stdout and (work / "p.toml").exists()


@pytest.mark.usefixtures("light_report")  # the subject: history's output, not the report
def test_a_non_ascii_arm_name_under_a_non_utf8_locale_is_escaped(work, monkeypatch):
    put(work, "arm.toml", profile_with('name = "table1"', 'name = "b\u00e2ton"'))
    monkeypatch.chdir(work)
    argv = solve(work, "--profile", "arm.toml", "--out", "p.toml", "--db", "r.sqlite")
    assert cli.main(argv) in (exit_status.DONE, exit_status.CALIBRATION_FAILED)
    env = {**os.environ, "PYTHONIOENCODING": "ascii", "LC_ALL": "C"}
    done = run_child(["history", "--db", "r.sqlite"], cwd=work, env=env)
    assert done.returncode == 0, done.stderr
    assert "b\\xe2ton" in done.stdout and "Traceback" not in done.stderr


# --- 8. signals --------------------------------------------------------------------------------


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGUSR1, signal.SIGALRM])
def test_a_terminating_signal_during_solve_leaves_nothing_and_exits_128_plus_n(work, sig):
    before = snapshot(work)
    argv = [*solve(work, "--out", str(work / "p.toml")), "--db", str(work / "r.sqlite")]
    child = start_armcal([*argv, "--algo", "mcso+lm"])
    assert child.stderr is not None
    first = child.stderr.readline()  # the job's first progress line: its handlers are in place
    child.send_signal(sig)
    _, err = child.communicate(timeout=60)
    err = first + err
    assert child.returncode == 128 + sig, err
    assert f"terminated ({signal.Signals(sig).name})" in err and "Traceback" not in err
    assert snapshot(work) == before  # no report folder, no lock, no parameter file


# --- 9. the smaller items ----------------------------------------------------------------------


@pytest.mark.usefixtures("light_report")  # the subject: where the database goes
def test_a_relative_xdg_data_home_is_ignored(work, monkeypatch, tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("XDG_DATA_HOME", "rel")
    monkeypatch.delenv("ARMCAL_DB", raising=False)
    monkeypatch.chdir(work)
    assert cli.main(solve(work, "--out", "p.toml")) in (0, 1)
    assert not (work / "rel").exists()
    assert (home / ".local" / "share" / "armcal" / "records.sqlite").exists()


# --- 5. repeated data --------------------------------------------------------------------------


def test_a_pose_file_repeated_ten_times_never_gets_a_better_verdict(work, capsys, monkeypatch):
    """It turned FAIL (49.7 um, exit 1) into PASS (13.8 um, exit 0): copies counted as evidence.
    Exact copies are refused, naming the lines, nothing written."""
    header, *rows = (work / "poses.csv").read_text().splitlines()
    put(work, "p10.csv", "\n".join([header, *rows * 10]) + "\n")
    monkeypatch.chdir(work)
    argv = ["solve", "p10.csv", *SOLVE, "--length", "A-B=300", "--out", "p.toml"]
    err = refused([*argv, "--db", "r.sqlite"], capsys, work)
    copies = len(rows) * 9
    assert f"{copies} pose(s) given twice exactly (line {len(rows) + 2} repeats line 2" in err


def test_a_journal_with_a_pose_given_twice_is_refused(work, capsys):
    doc = json.loads(json.dumps(GOOD_JOURNAL))
    doc["poses"].append(doc["poses"][0])
    path = put(work, "j.json", json.dumps(doc))
    err = refused(["acquire", "--simulate", "--journal", path], capsys, work)
    assert f"pose {len(doc['poses'])} repeats pose 1" in err


def test_a_journal_completed_yesterday_is_refused(work, capsys):
    doc = json.loads(json.dumps(GOOD_JOURNAL)) | {"completed_utc": "yesterday"}
    path = put(work, "j.json", json.dumps(doc))
    err = refused(["acquire", "--simulate", "--journal", path], capsys, work)
    assert "completed_utc must be a timestamp like 2026-12-17T08:11:12Z: 'yesterday'" in err


# --- 7. options honoured -----------------------------------------------------------------------


@pytest.mark.usefixtures("light_report")  # the subject: the seats verified, not the report
def test_verify_poses_verifies_exactly_the_seats_given(work, capsys, monkeypatch):
    """``--seats X,Y`` verified whatever seats the file held and recorded a PASS."""
    monkeypatch.chdir(work)
    argv = ["verify", "--params", "params.toml", "--poses", "poses.csv", "--db", "r.sqlite"]
    err = refused([*argv, "--seats", "X,Y"], capsys, work)
    assert "--seats X,Y: poses.csv has no poses in seat(s) X, Y (its seats: A, B)" in err
    cli.main([*argv, "--seats", "B", "--json", "--report", "rep"])
    shown = json.loads(capsys.readouterr().out)
    assert [seat["seat"] for seat in shown["seats"]] == ["B"]


def test_free_space_for_the_record_is_checked_before_the_capture(work, capsys, monkeypatch):
    """A records database on a full disk was found only after the parameter file (exit 4)."""
    from test_hostile_inputs import FAST, tiny_mount

    monkeypatch.chdir(work)
    with tiny_mount(work / "small", "size=1m"):
        argv = ["calibrate", "--simulate", *FAST, "--out", "p.toml", "--db", "small/r.sqlite"]
        err = refused(argv, capsys, work)
    assert "not enough free space for the records database small/r.sqlite" in err


@pytest.mark.usefixtures("light_report")  # the subject: the summary and --json, not the report
def test_near_copies_are_counted_in_the_summary_and_json(work, capsys, monkeypatch):
    """Each pose beside a copy 0.01 deg away: no exact copy, but no new evidence either."""
    header, *rows = (work / "poses.csv").read_text().splitlines()
    nudged = []
    for row in rows:
        cells = row.split(",")
        nudged += [row, ",".join([f"{float(cells[0]) + 0.01:.9f}", *cells[1:]])]
    put(work, "near.csv", "\n".join([header, *nudged]) + "\n")
    monkeypatch.chdir(work)
    argv = ["solve", "near.csv", *SOLVE, "--length", "A-B=300"]
    cli.main([*argv, "--json"])
    notes = json.loads(capsys.readouterr().out)["notes"]
    count = f"{len(nudged)} of {len(nudged)} poses lie within 5 deg (joint space) of another"
    assert any(count in note for note in notes), notes
    cli.main(argv)
    assert count in capsys.readouterr().out


def test_a_report_folder_that_is_not_empty_is_refused(work, capsys, monkeypatch):
    """The input file's own folder was accepted as --report."""
    monkeypatch.chdir(work)
    (work / "data").mkdir()
    shutil.copy(work / "poses.csv", work / "data" / "poses.csv")
    argv = ["solve", "data/poses.csv", *SOLVE, "--out", "p.toml", "--db", "r.sqlite"]
    assert "is not empty: --report takes a new or empty folder" in refused(
        [*argv, "--report", "data"], capsys, work
    )
    for folder in ("data",):
        argv = solve(work, "--out", "p.toml", "--db", "r.sqlite", "--report", folder)
        assert "is not empty: --report takes a new or empty folder" in refused(argv, capsys, work)


def test_a_4300_digit_option_is_not_echoed_whole(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    for option in ("--seed", "--holdout"):
        err = refused(solve(work, option, "1" * 4300), capsys, work)
        assert "1111... (4300 chars) is not in" in err and "1" * 100 not in err


def test_a_bar_too_long_to_place_is_named(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    argv = ["simulate-poses", "--seats", "A,B", "--length", "A-B=5000", "--out", "s.csv"]
    assert "--length A-B=5000 puts a seat where the arm cannot reach it" in refused(
        argv, capsys, work
    )


def at_the_fits_last_stage(child: subprocess.Popen[str], act) -> tuple[int, str]:
    """``act()`` once ``child`` (a solve) reaches the fit's last stage, before its outputs are
    made; its status and stderr."""
    assert child.stderr is not None
    seen = []
    for line in child.stderr:
        seen.append(line)
        if "validation" in line:
            break
    act()
    _, rest = child.communicate(timeout=60)
    return child.returncode, "".join(seen) + rest


def test_a_working_folder_renamed_mid_run_leaves_no_partial_outputs(work):
    """The report's folders made the moved folder again, the job wrote everything there, and
    its lock stayed in the moved folder."""
    (work / "run").mkdir()
    shutil.copy(work / "poses.csv", work / "run" / "poses.csv")
    argv = ["solve", str(work / "run" / "poses.csv"), *SOLVE, "--length", "A-B=300"]
    child = start_armcal([*argv, "--out", str(work / "run" / "p.toml"), "--db", str(work / "r.db")])
    status, err = at_the_fits_last_stage(child, lambda: (work / "run").rename(work / "moved"))
    assert status == exit_status.BAD_INPUT, err
    assert f"the folder {work / 'run'} of" in err and "moved or removed during the run" in err
    assert not (work / "run").exists()
    assert sorted(p.name for p in (work / "moved").iterdir()) == ["poses.csv"]


@pytest.mark.parametrize("when", ["before the start", "at the fit's last stage"])
def test_a_working_folder_removed_is_reported_without_a_traceback(work, when):
    """Relative names in a removed working folder: ``os.getcwd()`` failed wherever a path was
    made absolute, and ``solve`` ended in a FileNotFoundError traceback."""
    run = work / "run"
    run.mkdir()
    shutil.copy(work / "poses.csv", run / "poses.csv")
    argv = ["solve", "poses.csv", *SOLVE, "--length", "A-B=300", "--out", "p.toml"]
    argv += ["--db", str(work / "r.db")]
    if when == "before the start":  # the shell is in it when it goes
        shell = f'cd {run} && rm -r {run} && exec {sys.executable} -m armcal "$@"'
        done = subprocess.run(["sh", "-c", shell, "sh", *argv], capture_output=True, text=True)
        status, err = done.returncode, done.stderr
    else:
        child = start_armcal(argv, cwd=run)
        status, err = at_the_fits_last_stage(child, lambda: shutil.rmtree(run))
    assert status == exit_status.BAD_INPUT, err
    assert "Traceback" not in err
    named = "" if when == "before the start" else f" {run}"  # as it was when armcal started
    assert f"the working folder{named} no longer exists (removed before or during" in err
    assert sorted(p.name for p in work.iterdir()) == ["arm.toml", "params.toml", "poses.csv"]


def test_a_journal_with_a_seat_overfilled_is_refused(work, capsys):
    doc = json.loads(json.dumps(GOOD_JOURNAL))
    for i in range(doc["settings"]["poses_per_seat"]):
        copy = json.loads(json.dumps(doc["poses"][0]))
        copy["readings_deg"][0] += 10.0 * (i + 1)
        doc["poses"].append(copy)
    path = put(work, "j.json", json.dumps(doc))
    err = refused(["acquire", "--simulate", "--journal", path], capsys, work)
    assert "hold more poses than the settings' poses_per_seat" in err
