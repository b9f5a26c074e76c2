"""Clumsy and hostile inputs through the real command line (issue 11's lists and more of the same).

Every case must end with exit status 2, a message naming what was wrong and no traceback, and
leave every file in its folder as it was: nothing written, no input damaged. Commands run in
this process (``armcal.cli.main``) for speed; SIGTERM and the two-process cases run the command
as a child. A hang (a FIFO opened, a capture that can never end) fails by a 20 s alarm.
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import re
import shutil
import signal
import socket
import subprocess
import tomllib
from collections.abc import Callable, Collection, Iterator
from importlib import resources
from pathlib import Path

import pytest
from child_helpers import start_armcal, wait_for_poses
from encoder_helpers import no_leaks  # noqa: F401 - autouse

import armcal.drivers
from armcal import cli
from armcal.acquisition.journal import read_journal
from armcal.base import exit_status
from armcal.base.errors import ConfigError, DataFileError
from armcal.calib.profile import profile_from_dict
from armcal.drivers.config import parse_section

DATA = Path(__file__).parent.parent / "sim_fixtures" / "data"
PROFILE = (resources.files("armcal.calib.profiles") / "table1.toml").read_text()
#: A quick simulated operator and capture (0.3 s a pose).
FAST = ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--sim-transit-s", "0.4", "--hold-s", "0.1"]
CAN = '[encoders]\ntransport = "can"\n'
SERIAL = '[encoders]\ntransport = "serial"\ncounts_per_rev = 4096\n'


class Hang(Exception):
    pass


#: A command still running after this long hangs: far beyond any test's time on a loaded machine
#: (a solve here once took 20 s with the suite in worker processes beside six other jobs).
HANG_S = 120


@pytest.fixture(autouse=True)
def hang_alarm() -> Iterator[None]:
    def hung(signum, frame):
        raise Hang("the command hung")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(HANG_S)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


@pytest.fixture()
def work(tmp_path: Path) -> Path:
    """A folder with a good pose file, parameter file and profile."""
    shutil.copy(DATA / "table1_AB50_bar300.csv", tmp_path / "poses.csv")
    shutil.copy(DATA / "table1_AB50_bar300.truth.toml", tmp_path / "params.toml")
    (tmp_path / "arm.toml").write_text(PROFILE)
    return tmp_path


def snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry under ``folder``: kind, inode, size, content (regular files), link target."""
    out = {}
    for path in sorted(folder.rglob("*")):
        st = path.lstat()
        content = path.read_bytes() if path.is_file() and not path.is_symlink() else None
        link = os.readlink(path) if path.is_symlink() else None
        out[str(path.relative_to(folder))] = (st.st_mode, st.st_ino, st.st_size, content, link)
    return out


def refused(argv: list[str], capsys, folder: Path) -> str:
    """Run ``armcal argv``; assert exit 2, no traceback, ``folder`` untouched; return stderr."""
    before = snapshot(folder)
    try:
        code = cli.main(argv)
    except SystemExit as exit_:  # argparse refuses before armcal runs
        code = exit_.code
    err = capsys.readouterr().err
    assert code == exit_status.BAD_INPUT, err
    assert "Traceback" not in err
    assert snapshot(folder) == before
    return err


def put(folder: Path, name: str, content: str | bytes) -> str:
    path = folder / name
    path.write_bytes(content.encode() if isinstance(content, str) else content)
    return str(path)


def profile_with(old: str, new: str) -> str:
    assert old in PROFILE
    return PROFILE.replace(old, new, 1)


# --- files read --------------------------------------------------------------------------------

Case = Callable[[Path], list[str]]

FILE_CASES: dict[str, tuple[Case, str]] = {
    "profile not UTF-8": (
        lambda d: ["solve", "poses.csv", "--profile", put(d, "p.toml", b"[arm]\nname = '\xff'\n")],
        "not UTF-8",
    ),
    "params not UTF-8": (
        lambda d: ["fk", "--poses", "poses.csv", "--params", put(d, "x.toml", b"\xfe\xff[")],
        "not UTF-8",
    ),
    "config not UTF-8": (
        lambda d: ["encoders", "--config", put(d, "c.toml", b"[encoders]\n\x80"), "--once"],
        "not UTF-8",
    ),
    "fault schedule not UTF-8": (
        lambda d: [
            "acquire",
            "--simulate",
            "--journal",
            "j.json",
            "--sim-faults",
            put(d, "f.toml", b"\xc3\x28"),
        ],
        "not UTF-8",
    ),
    "profile is a folder": (
        lambda d: ["solve", "poses.csv", "--profile", str(d)],
        "is a folder, not a file",
    ),
    "params is a folder": (
        lambda d: ["fk", "--poses", "poses.csv", "--params", str(d)],
        "is a folder, not a file",
    ),
    "poses is a folder": (lambda d: ["solve", str(d)], "is a folder, not a file"),
    "poses is a FIFO": (
        lambda d: (os.mkfifo(d / "q.csv"), ["solve", str(d / "q.csv")])[1],
        "is a FIFO, not a file",
    ),
    "poses is a character device": (
        lambda d: ["fk", "--poses", "/dev/zero"],
        "is a character device, not a file",
    ),
    "profile with 1e300": (
        lambda d: [
            "solve",
            "poses.csv",
            "--profile",
            put(d, "p.toml", profile_with("395.0", "1e300")),
        ],
        "a length exceeds 100000 mm",
    ),
    "profile with an angle of 1e300": (
        lambda d: [
            "solve",
            "poses.csv",
            "--profile",
            put(d, "p.toml", profile_with("-90.0", "1e300")),
        ],
        "an angle exceeds 360 degrees",
    ),
    "profile nested too deeply": (
        lambda d: ["solve", "poses.csv", "--profile", put(d, "p.toml", "x = " + "[" * 5000)],
        "over armcal's input limit: more than 32 levels of nesting",
    ),
    "CSV cell over 131072 characters": (
        lambda d: [
            "solve",
            put(
                d,
                "q.csv",
                "theta1,theta2,theta3,theta4,theta5,theta6\n" + "1" * 200_000 + ",2,3,4,5,6\n",
            ),
        ],
        "over armcal's input limit: more than 65536 characters in a line",
    ),
    "CSV 1_0": (
        lambda d: [
            "solve",
            put(d, "q.csv", "theta1,theta2,theta3,theta4,theta5,theta6\n1_0,2,3,4,5,6\n"),
        ],
        "'1_0' is not a number",
    ),
    "CSV other scripts' digits": (
        lambda d: [
            "solve",
            put(d, "q.csv", "theta1,theta2,theta3,theta4,theta5,theta6\n\u0661\u0662,2,3,4,5,6\n"),
        ],
        "is not a number",
    ),
    "CSV 1e400": (
        lambda d: [
            "fk",
            "--poses",
            put(d, "q.csv", "theta1,theta2,theta3,theta4,theta5,theta6\n1e400,2,3,4,5,6\n"),
        ],
        "not a finite number",
    ),
    "CSV not UTF-8": (
        lambda d: ["solve", put(d, "q.csv", b"theta1,theta2\xff\n")],
        "not UTF-8",
    ),
    "journal nested deeply": (
        lambda d: ["acquire", "--simulate", "--journal", put(d, "j.json", "[" * 100_000)],
        "more than 32 levels of nesting",
    ),
    "journal with a string in fault_counts": (
        lambda d: [
            "acquire",
            "--simulate",
            "--journal",
            put(
                d,
                "j.json",
                '{"format": "armcal-acquisition-journal", "format_version": 1, '
                '"profile": "table1", "started_utc": "x", "settings": {"seats": ["A"]}, '
                '"runs": [], '
                '"poses": [], "duplicates": [], "faults": [], "fault_counts": {"crc": "many"}}',
            ),
        ],
        "fault_counts 'crc' must be a count",
    ),
    "journal is a FIFO": (
        lambda d: (os.mkfifo(d / "j.json"), ["acquire", "--simulate", "--journal", "j.json"])[1],
        "is a FIFO; an output must be a regular file",
    ),
}

ENCODER_CASES: dict[str, tuple[str, str]] = {
    "encoders = 5": ("encoders = 5\n", r"\[encoders\] must be a table"),
    "can = 5": (CAN + "can = 5\n", r"\[encoders.can\] must be a table"),
    "bus = 5": (CAN + "[encoders.can]\nbus = 5\n", r"\[encoders.can.bus\] must be a table"),
    "nested node ids": (
        CAN + "[encoders.can]\nnode_ids = [[1], [2], [3], [4], [5], [6]]\n",
        "node_ids must be integers in 1..127",
    ),
    "node ids a string": (CAN + "[encoders.can]\nnode_ids = '123456'\n", "node_ids needs 6"),
    "serial without port": (SERIAL, "serial needs a port"),
    "serial without counts": (
        '[encoders]\ntransport = "serial"\n[encoders.serial]\nport = "x"\n',
        "serial needs counts_per_rev",
    ),
    "register -1": (
        SERIAL + "[encoders.serial]\nport = 'x'\nregister = -1\n",
        "register must be an integer in 0..65535",
    ),
    "register 70000": (
        SERIAL + "[encoders.serial]\nport = 'x'\nregister = 70000\n",
        "register must be an integer in 0..65535",
    ),
    "register near the end": (
        SERIAL + "[encoders.serial]\nport = 'x'\nregister = 65535\n",
        "run past 65535",
    ),
    "status_offset 200": (
        SERIAL + "[encoders.serial]\nport = 'x'\nstatus_offset = 200\n",
        "status_offset must be an integer in 1..124",
    ),
    "offset_deg nan": (CAN + "offset_deg = nan\n", "offset_deg values must be finite numbers"),
    "offset_deg 1e9": (CAN + "offset_deg = 1e9\n", "offset_deg must be within -360..360"),
    "baudrate 1.5": (
        SERIAL + "[encoders.serial]\nport = 'x'\nbaudrate = 1.5\n",
        "baudrate must be an integer",
    ),
    "baudrate a string": (
        SERIAL + "[encoders.serial]\nport = 'x'\nbaudrate = 'fast'\n",
        "baudrate must be an integer",
    ),
    "counts_per_rev 0": (CAN + "counts_per_rev = 0\n", r"counts_per_rev must be in 2\.\.2\*\*32"),
    "counts_per_rev 2**40": (CAN + "counts_per_rev = 1099511627776\n", "counts_per_rev must be"),
    "direction 0": (CAN + "direction = 0\n", r"direction must be \+1 or -1"),
    "sync_rate_hz inf": (
        CAN + "[encoders.can]\nsync_rate_hz = inf\n",
        "sync_rate_hz must be a number in 0.1..1000",
    ),
    "heartbeat timeout negative": (
        CAN + "[encoders.can]\nheartbeat_timeout_s = -1\n",
        "heartbeat_timeout_s must be a positive finite number",
    ),
    "sdo timeout nan": (
        CAN + "[encoders.can]\nsdo_timeout_s = nan\n",
        "sdo_timeout_s must be a positive finite number",
    ),
    "response timeout negative": (
        SERIAL + "[encoders.serial]\nport = 'x'\nresponse_timeout_s = -1\n",
        "response_timeout_s must be a positive finite number",
    ),
    "alarm_mask -1": (
        SERIAL + "[encoders.serial]\nport = 'x'\nalarm_mask = -1\n",
        "alarm_mask must be an integer in 0..65535",
    ),
    "start_nodes a string": (
        CAN + "[encoders.can]\nstart_nodes = 'yes'\n",
        "start_nodes must be true or false",
    ),
    "channel a table": (CAN + "[encoders.can.channel]\nx = 1\n", "channel must be"),
    "unknown key": (CAN + "[encoders.can]\nbitrate = 5\n", "unknown key"),
}

FAULT_CASES: dict[str, tuple[str, str]] = {
    "at_s a string": (
        '[[fault]]\nat_s = "soon"\naction = "silence"\nnode = 1\n',
        "at_s must be seconds",
    ),
    "at_s negative": ("[[fault]]\nat_s = -1\naction = 'silence'\nnode = 1\n", "at_s must be"),
    "fault = 5": ("fault = 5\n", r"fault must be \[\[fault\]\] tables"),
    "node 99": (
        "[[fault]]\nat_s = 1\naction = 'silence'\nnode = 99\n",
        r"node 99 for 'silence': the simulator has \[1, 2, 3, 4, 5, 6\]",
    ),
    "node missing": ("[[fault]]\nat_s = 1\naction = 'drop'\n", "node 0 for 'drop'"),
    "negative count": (
        "[[fault]]\nat_s = 1\naction = 'drop'\nnode = 2\ncount = -1\n",
        "count must be an integer",
    ),
    "duration inf": (
        "[[fault]]\nat_s = 1\naction = 'silence'\nnode = 2\nduration_s = inf\n",
        "duration_s must be seconds",
    ),
    "unknown action": ("[[fault]]\nat_s = 1\naction = 'explode'\nnode = 2\n", "unknown action"),
    "unknown key": ("[[fault]]\nat_s = 1\naction = 'drop'\nnode = 2\nwhen = 3\n", "unknown key"),
    "missing version": ("[[fault]]\nat_s = 1\naction = 'drop'\nnode = 2\n", "format_version"),
}


@pytest.mark.parametrize("case", FILE_CASES)
def test_a_bad_input_file_is_refused(work, capsys, monkeypatch, case):
    make, message = FILE_CASES[case]
    monkeypatch.chdir(work)
    argv = make(work)
    assert message in refused(argv, capsys, work)


@pytest.mark.parametrize("case", ENCODER_CASES)
def test_a_bad_encoder_configuration_is_refused(tmp_path, capsys, case):
    text, message = ENCODER_CASES[case]
    path = put(tmp_path, "arm.toml", text)
    err = refused(["encoders", "--config", path, "--once"], capsys, tmp_path)
    assert path in err
    assert re.search(message, err), err


@pytest.mark.parametrize(
    ("case", "transport"), [(case, "can") for case in FAULT_CASES] + [("node 99", "serial")]
)
def test_a_bad_fault_schedule_is_refused(tmp_path, capsys, monkeypatch, case, transport):
    text, message = FAULT_CASES[case]
    if case == "node 99" and transport == "serial":
        text = text.replace("'silence'", "'drop'")
        message = message.replace("'silence'", "'drop'")
    version = "" if case == "missing version" else "format_version = 1\n"
    path = put(tmp_path, "faults.toml", version + text)
    monkeypatch.chdir(tmp_path)
    argv = ["acquire", "--simulate", "--transport", transport, "--journal", "j.json"]
    err = refused([*argv, "--sim-faults", path], capsys, tmp_path)
    assert re.search(message, err), err


# --- seeded mutations: every field of a good document replaced by a value of the wrong kind ----

WRONG = [None, True, -1, 0, 2**70, 1.5, float("nan"), float("inf"), "", "x", [], [[1]] * 6, {}]
GOOD_JOURNAL = {
    "format": "armcal-acquisition-journal",
    "format_version": 1,
    "profile": "table1",
    "started_utc": "x",
    "settings": {"seats": ["A"], "poses_per_seat": 3},
    "runs": [{}],
    "poses": [
        {
            "seat": "A",
            "timestamp_s": 1.0,
            "readings_deg": [1, 2, 3, 4, 5, 6],
            "stillness": {"window_s": 0.2, "samples": 3, "span_deg": [0] * 6, "max_poll_s": None},
        }
    ],
    "duplicates": [
        {"seat": "A", "timestamp_s": 1.0, "readings_deg": [1] * 6, "distance_deg": 1, "nearest": 0}
    ],
    "faults": [],
    "fault_counts": {"crc": 1},
}
GOOD_SERIAL = {
    "transport": "serial",
    "counts_per_rev": 4096,
    "offset_deg": 0.0,
    "serial": {
        "port": "x",
        "baudrate": 9600,
        "addresses": [1, 2, 3, 4, 5, 6],
        "register": 0,
        "status_offset": 2,
        "alarm_mask": 1,
        "response_timeout_s": 0.05,
    },
}
GOOD_CAN = {
    "transport": "can",
    "direction": [1, -1, 1, 1, 1, 1],
    "can": {
        "channel": "x",
        "node_ids": [1, 2, 3, 4, 5, 6],
        "sync_rate_hz": 100.0,
        "heartbeat_timeout_s": 3.0,
        "sdo_timeout_s": 0.5,
        "start_nodes": True,
    },
}


def _kind(value: object) -> str:
    if isinstance(value, bool):
        return "bool"
    return "number" if isinstance(value, int | float) else type(value).__name__


def mutations(
    doc: object, rng: random.Random, n: int, valid: Collection[tuple] = ()
) -> Iterator[tuple[object, tuple]]:
    """``n`` copies of ``doc``, each with one field replaced by a value of another type (or,
    for a number, ``nan``/``inf``/``2**70``), and the place changed. Each copy must be
    refused, except at the places in ``valid`` (a key that takes several types, named with
    the reason by the caller)."""
    places = [p for p in _places(doc) if p not in valid]
    for _ in range(n):
        copy = json.loads(json.dumps(doc))
        *parents, key = rng.choice(places)
        node = copy
        for k in parents:
            node = node[k]
        kind = _kind(node[key])
        wrong = [w for w in WRONG if _kind(w) != kind and not (kind == "number" and w is True)]
        if kind == "number":
            wrong += [float("nan"), float("inf")]
        node[key] = rng.choice(wrong)
        yield copy, (*parents, key)


def _places(doc: object, prefix: tuple = ()) -> Iterator[tuple]:
    items = (
        doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    )
    for key, value in items:
        yield (*prefix, key)
        yield from _places(value, (*prefix, key))


def test_mutated_journals_are_refused_as_malformed(tmp_path):
    path = tmp_path / "j.json"
    # max_poll_s is null for CAN samples, a number for serial ones
    valid = {("poses", 0, "stillness", "max_poll_s")}
    for doc, place in mutations(GOOD_JOURNAL, random.Random(11), 400, valid):
        path.write_text(json.dumps(doc))
        with pytest.raises(DataFileError):  # accepted, or anything else, fails
            read_journal(path)
            print("accepted:", place)


def test_a_journal_reading_that_is_not_a_number_is_named_by_its_place(tmp_path):
    doc = json.loads(json.dumps(GOOD_JOURNAL))
    doc["poses"][0]["readings_deg"][4] = float("nan")
    path = tmp_path / "j.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFileError, match=r"pose 1: readings_deg\[4\] must be a finite number"):
        read_journal(path)


@pytest.mark.parametrize("good", [GOOD_SERIAL, GOOD_CAN], ids=["serial", "can"])
def test_mutated_encoder_sections_are_refused_by_key(good):
    # python-can takes integer channels (kvaser 0, pcan); direction may be one sign for all;
    # a heartbeat timeout may be absent (null: not watched)
    valid = {("can", "channel"), ("direction",), ("can", "heartbeat_timeout_s")}
    for doc, place in mutations(good, random.Random(12), 400, valid):
        with pytest.raises(ConfigError):
            backend, kwargs = parse_section(doc)
            armcal.drivers.source_class(backend)(**kwargs)  # validates, does not open
            print("accepted:", place)


def test_mutated_profiles_are_refused_by_key():
    valid = {("arm", "description")}  # free text armcal does not read
    for doc, place in mutations(tomllib.loads(PROFILE), random.Random(13), 400, valid):
        with pytest.raises(ConfigError):
            profile_from_dict(doc, "mutated")
            print("accepted:", place)


# --- options -------------------------------------------------------------------------------------

OPTION_CASES: dict[str, tuple[list[str], str]] = {
    "solve --seed -1": (["solve", "poses.csv", "--seed", "-1"], "argument --seed: -1 is not in"),
    "solve --seed 2**64": (["solve", "poses.csv", "--seed", str(2**64)], "argument --seed"),
    "solve --length 1e400": (
        ["solve", "poses.csv", "--length", "A-B=1e400"],
        "'A-B=1e400': the length must be finite and above 0 mm",
    ),
    "solve --length 3e6": (["solve", "poses.csv", "--length", "A-B=3000000"], "is impossible"),
    "solve --length nan": (["solve", "poses.csv", "--length", "A-B=nan"], "A-B=nan"),
    "solve --iterations 0": (["solve", "poses.csv", "--iterations", "0"], "--iterations: 0"),
    "solve --holdout 0.01": (["solve", "poses.csv", "--holdout", "0.01"], "at least 4 per seat"),
    "solve --holdout nan": (["solve", "poses.csv", "--holdout", "nan"], "--holdout: nan"),
    "acquire --sim-seed -1": (
        ["acquire", "--simulate", "--journal", "j.json", "--sim-seed", "-1"],
        "argument --sim-seed: -1 is not in",
    ),
    "acquire --still-tol-deg 1e9": (
        ["acquire", "--simulate", "--journal", "j.json", "--still-tol-deg", "1e9"],
        "still_tol_deg must be a number in (0, 0.5]",
    ),
    "acquire --hold-s inf": (
        ["acquire", "--simulate", "--journal", "j.json", "--hold-s", "inf"],
        "hold_s must be a number in (0, 30]",
    ),
    "acquire --min-separation-deg 400": (
        ["acquire", "--simulate", "--journal", "j.json", "--min-separation-deg", "400"],
        "min_separation_deg must be a number in (0, 180]",
    ),
    "acquire --max-gap-s nan": (
        ["acquire", "--simulate", "--journal", "j.json", "--max-gap-s", "nan"],
        "max_gap_s must be a number",
    ),
    "acquire --sim-hold-s shorter than --hold-s hung": (
        ["acquire", "--simulate", "--journal", "j.json", "--sim-hold-s", "0.2"],
        "holds still 0.2 s (--sim-hold-s), not longer than the 0.25 s",
    ),
    "acquire --poses-per-seat 0": (
        ["acquire", "--simulate", "--journal", "j.json", "--poses-per-seat", "0"],
        "--poses-per-seat: 0 is not in",
    ),
    "acquire --sim-move-s 0": (
        ["acquire", "--simulate", "--journal", "j.json", "--sim-move-s", "0"],
        "--sim-move-s: 0 is not in",
    ),
    "acquire --seats A,A": (
        ["acquire", "--simulate", "--journal", "j.json", "--seats", "A,A"],
        "seats must be distinct",
    ),
    "encoders --refresh-hz 0": (
        ["encoders", "--transport", "can", "--refresh-hz", "0"],
        "argument --refresh-hz: 0 is not in (0, 1000]",
    ),
    "encoders --baudrate 1": (
        [
            "encoders",
            "--transport",
            "serial",
            "--port",
            "x",
            "--counts-per-rev",
            "4096",
            "--baudrate",
            "1",
        ],
        "--baudrate: 1",
    ),
    "encoders --counts-per-rev 0": (
        ["encoders", "--transport", "can", "--counts-per-rev", "0"],
        "--counts-per-rev: 0 is not in",
    ),
    "simulate-poses --n -5": (["simulate-poses", "--out", "x.csv", "--n", "-5"], "--n: -5"),
    "simulate-poses --encoder-noise-deg -1": (
        ["simulate-poses", "--out", "x.csv", "--encoder-noise-deg", "-1"],
        "--encoder-noise-deg",
    ),
    "simulate-poses --seats empty": (
        ["simulate-poses", "--out", "x.csv", "--seats", ","],
        "--seats: distinct seat names",
    ),
    "simulate-poses --seats A,A": (
        ["simulate-poses", "--out", "x.csv", "--seats", "A,A"],
        "--seats: distinct seat names",
    ),
    "simulate-encoders --seed -1": (
        ["simulate-encoders", "--transport", "can", "--seed", "-1"],
        "--seed: -1 is not in",
    ),
    "simulate-encoders --duration-s inf": (
        ["simulate-encoders", "--transport", "can", "--duration-s", "inf"],
        "--duration-s: inf",
    ),
    "solve --seed in full-width digits": (["solve", "poses.csv", "--seed", "\uff15"], "--seed: "),
    "acquire --poses-per-seat 1_0": (
        ["acquire", "--simulate", "--journal", "j.json", "--poses-per-seat", "1_0"],
        "--poses-per-seat: '1_0' is not an integer",
    ),
    "acquire --hold-s 1_0": (
        ["acquire", "--simulate", "--journal", "j.json", "--hold-s", "1_0"],
        "--hold-s: '1_0' is not a number",
    ),
    "verify --tol-point-mm inf passed anything": (
        ["verify", "--params", "params.toml", "--poses", "poses.csv", "--tol-point-mm", "inf"],
        "--tol-point-mm: inf is not in (0, 100]",
    ),
    "verify --tol-length-mm 1e400": (
        ["verify", "--params", "params.toml", "--poses", "poses.csv", "--tol-length-mm", "1e400"],
        "--tol-length-mm: 1e400 is not in",
    ),
    "verify with an impossible bar": (
        ["verify", "--params", "params.toml", "--poses", "poses.csv", "--length", "A-B=1e-9"],
        "length reference A-B = 1e-09 mm is impossible",
    ),
    "verify --params empty": (["verify", "--params", "", "--poses", "poses.csv"], "--params: an"),
    "fk --params empty": (["fk", "--poses", "poses.csv", "--params", ""], "--params: an empty"),
    "acquire --journal empty": (
        ["acquire", "--simulate", "--journal", ""],
        "--journal: an empty path names no file",
    ),
    "simulate-encoders --faults empty": (
        ["simulate-encoders", "--transport", "can", "--faults", ""],
        "--faults: an empty path",
    ),
    "calibrate plan the fit would refuse": (
        ["calibrate", "--simulate", "--seats", "A,B", "--poses-per-seat", "15", "--out", "p.toml"],
        "too few poses in seat A: 11 for training, at least 12 needed",
    ),
    "tui plan the fit would refuse": (
        ["tui", "--simulate", "--poses-per-seat", "12", "--out", "p.toml"],
        "too few poses in seat A: 9 for training",
    ),
}


@pytest.mark.parametrize("case", OPTION_CASES)
def test_an_option_out_of_its_range_is_refused(work, capsys, monkeypatch, case):
    argv, message = OPTION_CASES[case]
    monkeypatch.chdir(work)
    assert message in refused(argv, capsys, work)


# --- outputs -------------------------------------------------------------------------------------


def _socket(path: Path) -> None:
    with socket.socket(socket.AF_UNIX) as s:
        s.bind(str(path))


OUTPUT_CASES: dict[str, tuple[Case, str]] = {
    "--out in a missing folder": (
        lambda d: ["solve", "poses.csv", "--out", "nowhere/p.toml"],
        "does not exist",
    ),
    "--out a folder": (lambda d: ["solve", "poses.csv", "--out", str(d)], "is a folder"),
    "--out a FIFO": (
        lambda d: (os.mkfifo(d / "f"), ["fk", "--poses", "poses.csv", "--out", "f"])[1],
        "f is a FIFO; an output must be a regular file",
    ),
    "--out a socket": (
        lambda d: (_socket(d / "s"), ["solve", "poses.csv", "--out", "s"])[1],
        "s is a socket",
    ),
    "--out a symlink to /dev/zero": (
        lambda d: ((d / "z").symlink_to("/dev/zero"), ["solve", "poses.csv", "--out", "z"])[1],
        "z is a character device",
    ),
    "--out a symlink to the input": (
        lambda d: (
            (d / "l.csv").symlink_to(d / "poses.csv"),
            ["fk", "--poses", "poses.csv", "--out", "l.csv"],
        )[1],
        "--out l.csv is also the input --poses poses.csv",
    ),
    "--out a dangling symlink into a missing folder": (
        lambda d: (
            (d / "l").symlink_to(d / "gone" / "p.toml"),
            ["solve", "poses.csv", "--out", "l"],
        )[1],
        "gone does not exist",
    ),
    "--out with a second hard link": (
        lambda d: (
            os.link(d / "params.toml", d / "copy.toml"),
            ["solve", "poses.csv", "--out", "params.toml"],
        )[1],
        "has 2 hard links",
    ),
    "fk --poses q --out q": (
        lambda d: ["fk", "--poses", "poses.csv", "--out", "./poses.csv"],
        "is also the input --poses",
    ),
    "solve --profile p --out p": (
        lambda d: ["solve", "poses.csv", "--profile", "arm.toml", "--out", "arm.toml"],
        "--out arm.toml is also the input --profile arm.toml",
    ),
    "--journal j --poses-out j": (
        lambda d: [
            "calibrate",
            "--simulate",
            "--journal",
            "j.json",
            "--poses-out",
            "j.json",
            "--out",
            "p.toml",
        ],
        "name the same file j.json",
    ),
    "--journal is the --out": (
        lambda d: ["acquire", "--simulate", "--journal", "j.json", "--out", "j.json"],
        "name the same file",
    ),
    "simulate-poses --out x --truth x": (
        lambda d: ["simulate-poses", "--out", "x", "--truth", "x"],
        "name the same file",
    ),
    "acquire --journal is the --config": (
        lambda d: ["acquire", "--config", put(d, "c.toml", CAN), "--journal", "c.toml"],
        "--journal c.toml is also the input --config",
    ),
    "tui --params is the --out": (
        lambda d: ["tui", "--simulate", "--params", "params.toml", "--out", "params.toml"],
        "is also the input --params",
    ),
    "--out beside a user's file of its lock's name": (
        lambda d: (
            put(d, "Gemfile.lock", "GEM\n  specs:\n"),
            ["fk", "--poses", "poses.csv", "--out", "Gemfile"],
        )[1],
        "Gemfile.lock is not armcal's lock file",
    ),
    "--out with a trailing slash": (
        lambda d: ["solve", "poses.csv", "--out", "p.toml/"],
        "p.toml/ ends with /: it names a folder",
    ),
    "--out too long a name for its temporary file": (
        lambda d: ["solve", "poses.csv", "--out", "p" * 240],
        "the name is too long: its temporary file would need 266 bytes",
    ),
    "--out empty": (lambda d: ["solve", "poses.csv", "--out", ""], "--out: an empty path"),
}


@pytest.mark.parametrize("case", OUTPUT_CASES)
def test_an_output_that_breaks_the_rules_is_refused_and_nothing_changes(
    work, capsys, monkeypatch, case
):
    make, message = OUTPUT_CASES[case]
    monkeypatch.chdir(work)
    argv = make(work)
    assert message in refused(argv, capsys, work)


@contextlib.contextmanager
def tiny_mount(folder: Path, options: str) -> Iterator[Path]:
    """A tmpfs at ``folder`` (root only) with ``options``, unmounted afterwards."""
    folder.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True
    )
    if done.returncode:
        pytest.skip(f"cannot mount a tmpfs: {done.stderr.decode().strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=True)


def test_a_read_only_folder_is_refused_before_work(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    with tiny_mount(work / "ro", "ro,size=64k"):
        err = refused(["solve", "poses.csv", "--out", "ro/p.toml"], capsys, work)
    assert "the folder" in err and "is not writable" in err


def test_a_full_disk_is_a_message_and_the_journal_keeps_the_poses(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    with tiny_mount(work / "full", "size=16k"):
        with contextlib.suppress(OSError):
            (work / "full" / "filler").write_bytes(b"x" * 1_000_000)
        argv = ["acquire", "--simulate", *FAST, "--poses-per-seat", "3", "--journal", "j.json"]
        code = cli.main([*argv, "--out", "full/poses.csv"])
        err = capsys.readouterr().err
        assert code == exit_status.BAD_INPUT and "Traceback" not in err
        assert "cannot write full/poses.csv: the disk is full" in err
        assert sorted(p.name for p in (work / "full").iterdir()) == ["filler"]
    assert len(read_journal(work / "j.json").poses) == 3


def test_a_full_disk_on_solve_leaves_the_old_parameter_file(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    before = snapshot(work)

    def full(fd, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "write", full)
    code = cli.main(["solve", "poses.csv", "--algo", "lm", "--out", "params.toml"])
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert code == exit_status.BAD_INPUT and "the disk is full" in err and "Traceback" not in err
    assert snapshot(work) == before


# --- signals ------------------------------------------------------------------------------------


def test_sigterm_saves_the_journal_says_so_and_exits_143(tmp_path):
    journal = tmp_path / "session.json"
    argv = ["acquire", "--simulate", *FAST, "--poses-per-seat", "40", "--journal", str(journal)]
    child = start_armcal(argv)
    wait_for_poses(journal)
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=30)
    assert child.returncode == exit_status.TERMINATED, err
    assert "terminated (SIGTERM)" in err and "Traceback" not in err
    saved = read_journal(journal)
    assert len(saved.poses) >= 1 and saved.runs
    assert sorted(p.name for p in tmp_path.iterdir()) == ["session.json"]
