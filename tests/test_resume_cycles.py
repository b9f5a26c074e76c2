"""Issue 18: a capture killed (kill -9) at different moments and run again always finishes.

Through the real command line, as a child process: ``calibrate --simulate`` of two seats x 40
poses and a bar, killed after 5 poses (seat A), after 38 (the change of seat) and after 55
(seat B), each time resumed by the same command; the last run ends with exit 0 and a parameter
file. A resumed simulated operator shakes the arm with fresh poses, not the ones it gave before,
and poses of a configuration the live spread check has not seen are not rejected.
"""

from __future__ import annotations

import signal
import subprocess
import sys

from child_helpers import start_armcal, wait_for_poses

from armcal.acquisition.journal import read_journal
from armcal.calib.paramfile import read_parameter_file

FAST = ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--sim-transit-s", "0.4", "--hold-s", "0.1"]


def test_three_kills_and_resumes_each_go_on_and_the_last_finishes(tmp_path):
    out = tmp_path / "p.toml"
    journal = tmp_path / "p.journal.json"
    argv = ["calibrate", "--simulate", "--seats", "A,B", "--poses-per-seat", "40"]
    argv += ["--length", "A-B=300", *FAST, "--algo", "lm", "--out", str(out)]
    argv += ["--db", str(tmp_path / "records.sqlite")]
    # the subject is the resumes, not the verdict: 80 poses in two seats bound the accuracy
    # honestly above the default 25 um (docs/volumetric.md), so the tolerances are wide
    argv += ["--tol-point-mm", "0.2", "--tol-length-mm", "0.2"]
    for kill_at in (5, 38, 55):
        child = start_armcal(argv)
        try:
            wait_for_poses(journal, kill_at, timeout_s=120.0)
        finally:
            child.send_signal(signal.SIGKILL)
            child.communicate()
        assert not out.exists()
    command = [sys.executable, "-m", "armcal", *argv]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert read_parameter_file(out).identification["pose_count"] == 80
    session = read_journal(journal)
    assert len(session.runs) == 4
    befores = [run["poses_before"] for run in session.runs[1:]]
    assert all(n >= kill for n, kill in zip(befores, (5, 38, 55), strict=True)), befores
    outliers = [r for r in session.rejections if r.kind == "outlier"]
    assert len(outliers) <= 3, [r.reason for r in outliers]
    # a resumed operator does not replay its earlier poses: few duplicates in all
    assert len(session.duplicates) <= 10, len(session.duplicates)
    assert "rejected: tip" not in done.stderr



def test_an_encoder_silent_for_good_ends_the_run_with_exit_3_naming_it(tmp_path):
    schedule = tmp_path / "faults.toml"
    schedule.write_text(
        'format_version = 1\n[[fault]]\nat_s = 1.0\naction = "silence"\nnode = 3\n'
        "duration_s = 1000\n"
    )
    journal = tmp_path / "j.json"
    argv = ["acquire", "--simulate", *FAST, "--poses-per-seat", "200", "--journal", str(journal)]
    argv += ["--give-up-s", "5"]  # the documented option; a technician's default is 20 s
    command = [sys.executable, "-m", "armcal", *argv, "--sim-faults", str(schedule)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 3, done.stderr[-2000:]
    # silent after the first poses: given up after --give-up-s without a good sample, exit 3
    assert "the hardware never answered" in done.stderr
    assert "no good sample from the encoders for 5 s" in done.stderr
    assert "node 3" in done.stderr and "Traceback" not in done.stderr
    assert journal.exists()  # what was captured before is kept


def test_manual_seat_change_without_stdin_is_refused_or_ends(tmp_path):
    journal = tmp_path / "j.json"
    argv = ["acquire", "--simulate", *FAST, "--seat-change", "manual", "--journal", str(journal)]
    line = " ".join([sys.executable, "-m", "armcal", *argv])
    closed = subprocess.run(["sh", "-c", f"exec {line} <&-"], capture_output=True, text=True)
    assert closed.returncode == 2 and "Traceback" not in closed.stderr
    assert "--seat-change manual waits for Enter on stdin, which is closed" in closed.stderr
    assert not journal.exists()
    command = [sys.executable, "-m", "armcal", *argv]
    at_eof = subprocess.run(
        command, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60
    )
    assert at_eof.returncode == 2, at_eof.stderr[-2000:]
    assert "stdin ended (EOF) while seat A waits for Enter: stopping" in at_eof.stderr
