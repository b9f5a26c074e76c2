"""Shared fixtures: the default profile and small simulated captures with known truth."""

from __future__ import annotations

import fcntl
import itertools
import json
import os
import pwd
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from armcal.calib.profile import ArmProfile, load_profile
from armcal.sim_fixtures.arm import NO_NOISE, SimulatedCapture, simulate_capture

#: Tests of ten seconds or more (bench/suite.py lists the slowest), the longest first, each a
#: test id or the start of one (a file: its tests): collected first, so that the workers start
#: them early and the rest fills in around them, instead of one of them running alone at the
#: end. scripts/test hands out one test at a time (``--dist load --maxschedchunk 1``): pytest-
#: xdist's other schedules give each worker a contiguous run of the collection, which would
#: queue all of these on one worker.
SLOW_FIRST = (
    "tests/test_resume_cycles.py::test_three_kills",
    "tests/test_certificate.py",
    "tests/test_tui.py::test_the_card_verifies_on_the_same_screen",
    "tests/test_resume_cycles.py",
    "tests/test_sessions.py::test_a_rerun_of_a_finished_calibration",
    "tests/test_hostile_round3.py::test_a_full_std",
    "tests/test_api.py",
    "tests/test_readonly_install.py",
    "tests/test_hostile_round2.py::test_a_signal_while_the_report_is_made",
    "tests/test_report.py",
    "tests/test_hostile_round2.py",
    "tests/test_tui_cli.py::test_simulate_starts_encoders",
    "tests/test_acquisition_cli.py",
    "tests/test_hostile_round3.py",
    "tests/test_sim_device.py",
    "tests/test_tui.py",
    "tests/test_guidance.py",
    "tests/test_cli_encoders.py",
    "tests/test_no_answer.py",
)


def _slow_rank(nodeid: str) -> int:
    ranks = (i for i, start in enumerate(SLOW_FIRST) if nodeid.startswith(start))
    return next(ranks, len(SLOW_FIRST))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The tests of :data:`SLOW_FIRST` first, in that order; the rest as collected."""
    items.sort(key=lambda item: _slow_rank(item.nodeid))


@pytest.fixture(scope="session")
def profile() -> ArmProfile:
    return load_profile()


@pytest.fixture(scope="session")
def clean_capture(profile) -> SimulatedCapture:
    """Noise-free poses in two seats, 40 each."""
    return simulate_capture(profile, seats=["A", "B"], n_per_seat=40, seed=11, noise=NO_NOISE)


@pytest.fixture(scope="session")
def noisy_capture(profile) -> SimulatedCapture:
    """One seat, 100 poses, default encoder and seating noise."""
    return simulate_capture(profile, seats=["A"], n_per_seat=100, seed=5)


@dataclass(frozen=True)
class SimulatedCalibration:
    """One ``calibrate --simulate --events json`` run through the real command line."""

    folder: Path
    returncode: int
    stdout: str
    stderr: str


#: The simulated operator and capture of the tests' quick simulated runs.
FAST = ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--sim-transit-s", "0.4", "--hold-s", "0.1"]


def once_per_run(tmp_path_factory, name: str, make: Callable[[Path], dict]) -> dict:
    """What ``make(folder)`` returns (JSON values), made once per test run in a folder shared by
    pytest-xdist's worker processes (under a lock: the first worker makes it, the others read
    it), or once in this process when the tests run without workers."""
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if run is None:
        return make(tmp_path_factory.mktemp(name))
    shared = tmp_path_factory.getbasetemp().parent / f"{name}-{run}"
    shared.mkdir(exist_ok=True)
    done = shared / "made.json"
    with (shared / "lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            (shared / "folder").mkdir()
            done.write_text(json.dumps(make(shared / "folder")))
        return json.loads(done.read_text())


@pytest.fixture(scope="session")
def simulated_calibration(tmp_path_factory) -> SimulatedCalibration:
    """A small simulated calibration (seats A, B, 15 poses each, a 300 mm bar, no hold-out,
    judged loosely), shared by the tests that read what one leaves: its events, its report and
    certificate (one capture and one PDF render for all of them, in every worker process)."""
    made = once_per_run(tmp_path_factory, "simulated-calibration", _calibrate)
    return SimulatedCalibration(Path(made["folder"]), *(made[k] for k in ("rc", "out", "err")))


def _calibrate(folder: Path) -> dict:
    argv = ["calibrate", "--simulate", *FAST, "--seats", "A,B", "--poses-per-seat", "15"]
    argv += ["--length", "A-B=300", "--algo", "lm", "--holdout", "0", "--tol-point-mm", "1"]
    argv += ["--tol-length-mm", "1"]  # 30 poses: a calibration this small fails the defaults
    argv += ["--out", str(folder / "p.toml"), "--events", "json", "--operator", "J. Tech"]
    argv += ["--db", str(folder / "records.sqlite")]
    done = subprocess.run(
        [sys.executable, "-m", "armcal", *argv], capture_output=True, text=True, timeout=600
    )
    return {"folder": str(folder), "rc": done.returncode, "out": done.stdout, "err": done.stderr}


#: The stand-in for report.pdf of :func:`light_report`: a PDF's header and end, no page.
LIGHT_PDF = b"%PDF-1.7\n% light_report: the report's PDF is not the subject of this test\n%%EOF\n"


@pytest.fixture
def light_report(monkeypatch) -> None:
    """For a test whose subject is not the report (sessions, records, the card, the API's
    example): the report is made without its plots and with a stand-in for report.pdf, in
    this process only (the two are most of a report's 1.65 s idle, docs/figures.md, and of
    its 11 s at load 8 to 9). report.json and report.html
    are rendered as ever and every file is written with the job's outputs, all or none. Every
    test without it renders the report whole (test_report.py, test_certificate.py and
    test_hostile_round2.py are about the report)."""
    from armcal.report import writer

    monkeypatch.setattr(writer, "draw_all", lambda doc: [])
    monkeypatch.setattr(writer, "pdf_bytes", lambda page: LIGHT_PDF)


@pytest.fixture(autouse=True)
def _own_working_folder(tmp_path_factory, monkeypatch) -> None:
    """Every test runs in a folder of its own, never the checkout: a command given no --out or
    --journal writes its defaults (params.toml, its journal and lock) where it runs, and two
    workers' tests there refused each other's run ("in use by another armcal run")."""
    monkeypatch.chdir(tmp_path_factory.mktemp("cwd"))


@pytest.fixture(autouse=True)
def records_db(tmp_path_factory, monkeypatch) -> Path:
    """Every test records calibrations in a database of its own, never the user's."""
    path = tmp_path_factory.mktemp("records") / "records.sqlite"
    monkeypatch.setenv("ARMCAL_DB", str(path))
    return path


def _postgres_bin() -> Path | None:
    """The folder of initdb and pg_ctl: on PATH, else Debian's /usr/lib/postgresql/N/bin."""
    found = shutil.which("pg_ctl")
    if found and shutil.which("initdb"):
        return Path(found).parent
    versions = sorted(Path("/usr/lib/postgresql").glob("*/bin/pg_ctl"), key=lambda p: p.parts)
    return versions[-1].parent if versions else None


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[Callable[[], str]]:
    """A throwaway PostgreSQL cluster (initdb, pg_ctl) on a Unix socket in a temporary folder,
    run as an unprivileged user (root drops to ``postgres`` or ``nobody``); yields a function
    that makes a new database and returns its ``postgresql://`` URL. Skipped, saying why, only
    where no server binaries can be had (scripts/setup installs Debian's postgresql)."""
    binaries = _postgres_bin()
    if binaries is None:
        pytest.skip("no PostgreSQL server binaries (initdb, pg_ctl): scripts/setup installs them")
    psycopg = pytest.importorskip("psycopg")
    top = Path(tempfile.mkdtemp(prefix="armcal-pg-"))  # not under pytest's 0700 folders
    as_user: list[str] = []
    if os.geteuid() == 0:
        user = next(u for u in ("postgres", "nobody") if _has_user(u))
        entry = pwd.getpwnam(user)
        os.chown(top, entry.pw_uid, entry.pw_gid)
        as_user = [
            "setpriv",
            f"--reuid={entry.pw_uid}",
            f"--regid={entry.pw_gid}",
            "--clear-groups",
        ]
    data, log, port = top / "data", top / "log", 5432

    def run(*command: str) -> None:
        subprocess.run([*as_user, *command], check=True, cwd=top, capture_output=True)

    run(str(binaries / "initdb"), "-D", str(data), "-U", "armcal", "--auth=trust", "-E", "UTF8")
    options = f"-c listen_addresses='' -k {top} -p {port} -c fsync=off"
    run(str(binaries / "pg_ctl"), "-D", str(data), "-l", str(log), "-o", options, "-w", "start")
    host = str(top).replace("/", "%2F")
    made = itertools.count(1)

    def new_database() -> str:
        name = f"armcal_{next(made)}"
        with psycopg.connect(f"postgresql://armcal@{host}:{port}/postgres", autocommit=True) as db:
            db.execute(f"CREATE DATABASE {name}")
        return f"postgresql://armcal@{host}:{port}/{name}"

    try:
        yield new_database
    finally:
        run(str(binaries / "pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop")
        shutil.rmtree(top, ignore_errors=True)


def _has_user(name: str) -> bool:
    try:
        pwd.getpwnam(name)
    except KeyError:
        return False
    return True
