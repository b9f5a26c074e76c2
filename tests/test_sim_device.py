"""The simulated encoders as a child process: read like hardware, reaped on every way out."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from encoder_helpers import ctrl_c_as_in_a_terminal

from armcal.base.errors import DriverError
from armcal.drivers import open_source
from armcal.sim_fixtures.device import SimulatedDevice, SimulatorSettings, _follow_instructions

ROOT = Path(__file__).resolve().parents[1]
#: Seconds a child gets to start (imports, building the arm) or to go away.
WAIT_S = 30.0


def gone(pid: int) -> bool:
    """The process no longer runs (reaped, or a zombie no one has reaped yet)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


def wait_gone(pid: int) -> bool:
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        if gone(pid):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("transport", ["can", "serial"])
def test_the_driver_reads_the_child_like_hardware(transport):
    placed = SimulatorSettings(transport, seats=("A", "B"), lengths_mm=(("A", "B", 300.0),))
    with SimulatedDevice(placed) as device:
        assert device.pid is not None and not gone(device.pid)
        assert device.truth.shape == (27,)
        # Read as the device says (a pty's answers need longer than a real encoder's 50 ms).
        with open_source(device.backend, **device.driver_kwargs) as source:
            samples = [source.read(2.0) for _ in range(20)]
        device.tell_operator({"op": "seat", "seat": "B"})  # reaches the child's stdin
    assert all(np.all(np.abs(s.angles_deg) <= 180.0) for s in samples)
    assert source.fault_counts == {}
    assert wait_gone(device.pid)
    with pytest.raises(DriverError, match="not running"):
        device.tell_operator({"op": "seat", "seat": "A"})


def test_instructions_reach_the_motion_one_json_line_each(capsys):
    class Motion:
        def __init__(self):
            self.told = []

        def instruct(self, instruction):
            self.told.append(instruction)

    motion = Motion()
    lines = (
        '{"op": "seat", "seat": "B"}\n\nnot json\n{"op": "swing", "joint": 4, "range_deg": 180}\n'
    )
    _follow_instructions(motion, io.StringIO(lines))
    assert motion.told == [
        {"op": "seat", "seat": "B"},
        {"op": "swing", "joint": 4, "range_deg": 180},
    ]
    assert "not a JSON instruction" in capsys.readouterr().err


def test_the_child_is_reaped_when_the_block_raises():
    with (
        pytest.raises(RuntimeError, match="boom"),
        SimulatedDevice(SimulatorSettings("can")) as device,
    ):
        pid = device.pid
        raise RuntimeError("boom")
    assert gone(pid)


PARENT = textwrap.dedent(
    """
    import sys, time
    from armcal.sim_fixtures.device import SimulatedDevice, SimulatorSettings
    with SimulatedDevice(SimulatorSettings("can")) as device:
        print(device.pid, flush=True)
        time.sleep(600)
    """
)


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "parent-killed"])
def test_no_simulator_outlives_its_parent(how):
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        preexec_fn=ctrl_c_as_in_a_terminal,
    )
    try:
        assert parent.stdout is not None
        child = int(parent.stdout.readline())
        assert not gone(child)
        os.kill(parent.pid, how)  # Ctrl-C: the parent's `with` stops the child; a kill: the
        parent.wait(WAIT_S)  # child sees its stdin close and exits by itself
        assert wait_gone(child), f"simulator {child} still running after its parent died"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


def test_a_run_from_a_folder_holding_junk_armcal_and_calib_folders_works(tmp_path):
    """The child is started with ``python -P``: the working directory cannot shadow the package."""
    for name in ("armcal", "calib", "sim_fixtures"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text("raise ImportError('junk, not armcal')\n")
    armcal = Path(sys.executable).parent / "armcal"  # the console script a user runs
    argv = [str(armcal), "acquire", "--simulate", "--seats", "A", "--poses-per-seat", "3"]
    argv += ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--hold-s", "0.1"]
    done = subprocess.run(
        [*argv, "--journal", "j.json", "--out", "p.csv"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert len((tmp_path / "p.csv").read_text().splitlines()) == 4  # header and 3 poses
