"""The CAN driver on a real kernel socket: SocketCAN ``vcan0`` (natively or in the UML guest).

Only what needs the kernel runs here: the driver against the simulated nodes with SYNC from
the kernel's broadcast manager, kernel filters really filtering, and an error frame. With
``ARMCAL_REQUIRE_VCAN=1`` (CI) a missing interface fails the suite instead of skipping it.
``ARMCAL_TEST_CAN`` names another interface (a real ``can0`` with encoders on it, say).
"""

import itertools
import json
import os
import queue
import socket
import subprocess
import sys
import threading
import time
import tomllib

import can
import pytest
import tomli_w
from cia_nodes import CPR as CIA_CPR
from cia_nodes import six_encoders
from encoder_helpers import (  # noqa: F401 - autouse fixture
    TIMEOUT_S,
    assert_coherent_ramp,
    no_leaks,
    ramp_motion,
)
from test_scan_commission import IDS, assert_exact

from armcal import cli
from armcal.acquisition.journal import read_journal
from armcal.drivers import open_source
from armcal.drivers.can_source import CanEncoderSource
from armcal.sim_fixtures.can_encoders import SimCanEncoders

pytestmark = pytest.mark.vcan

CHANNEL = os.environ.get("ARMCAL_TEST_CAN", "vcan0")
CPR = 1 << 19


@pytest.fixture(scope="module", autouse=True)
def kernel_can():
    """Fail (CI) or skip (elsewhere) when the kernel has no ``CHANNEL``."""
    try:
        with socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
            s.bind((CHANNEL,))
    except (OSError, AttributeError) as err:
        message = f"no SocketCAN interface {CHANNEL}: {err}"
        if os.environ.get("ARMCAL_REQUIRE_VCAN") == "1":
            pytest.fail(message)
        pytest.skip(message)


@pytest.fixture
def sim():
    with SimCanEncoders(ramp_motion, interface="socketcan", channel=CHANNEL) as nodes:
        yield nodes


def test_driver_reads_coherent_poses_over_the_kernel(sim):
    # 50 Hz: the guest has one slow CPU and the nodes are Python threads of this process.
    with open_source("can", interface="socketcan", channel=CHANNEL, sync_rate_hz=50) as source:
        assert source.scaling.counts_per_rev == (CPR,) * 6  # read by SDO over the socket
        samples = [source.read(TIMEOUT_S) for _ in range(30)]
    for sample in samples:
        assert_coherent_ramp(sample.angles_deg)
    counters = [s.sync_counter for s in samples]
    # Every SYNC is either a delivered pose or counted as lost (a late simulated answer).
    assert sum((b - a - 1) % 240 for a, b in itertools.pairwise(counters)) <= source.samples_lost


def test_kernel_filters_drop_other_frames_before_python():
    filters = CanEncoderSource(channel=CHANNEL)._kernel_filters()
    with (
        can.Bus(interface="socketcan", channel=CHANNEL, can_filters=filters) as rx,
        can.Bus(interface="socketcan", channel=CHANNEL) as tx,
    ):
        for cob_id in (0x123, 0x187, 0x707, 0x181, 0x7FF):
            tx.send(can.Message(arbitration_id=cob_id, data=b"\0\0\0\0", is_extended_id=False))
        # _recv_internal is below python-can's own software filtering: what it returns
        # came through the kernel's filter.
        msg, already_filtered = rx._recv_internal(TIMEOUT_S)
        assert already_filtered and msg.arbitration_id == 0x181
        assert rx._recv_internal(0.05)[0] is None


def test_bus_off_is_a_lost_bus_that_comes_back(sim):
    kwargs = {"interface": "socketcan", "channel": CHANNEL, "counts_per_rev": CPR}
    with open_source("can", **kwargs, sync_rate_hz=50) as source:  # the guest's one slow CPU
        source.read(TIMEOUT_S)
        sim.error_frame(bus_off=True)
        for _ in range(1000):
            sample = source.read(TIMEOUT_S)
            if any(e.kind == "lost" and e.end_s for e in sample.events):
                break
        lost = [e for e in source.events if e.kind == "lost"]
        assert lost[0].error == "LinkLostError" and "bus-off" in lost[0].message
        (back,) = [e for e in sample.events if e.kind == "lost"]
        assert back.incident == lost[0].incident and back.message.startswith("bus back after")
        assert_coherent_ramp(sample.angles_deg)
        assert_coherent_ramp(source.read(TIMEOUT_S).angles_deg)


def test_the_simulated_device_uses_vcan_where_it_exists():
    from armcal.sim_fixtures.device import KERNEL_BUS_SYNC_HZ, SimulatedDevice, SimulatorSettings

    with SimulatedDevice(SimulatorSettings("can", channel=CHANNEL)) as device:
        assert device.driver_kwargs == {
            "interface": "socketcan",
            "channel": CHANNEL,
            "sync_rate_hz": KERNEL_BUS_SYNC_HZ,  # Python nodes on a kernel socket
        }
        with open_source(device.backend, **device.driver_kwargs) as source:
            samples = [source.read(TIMEOUT_S) for _ in range(20)]
    assert len(samples) == 20 and source.scaling.counts_per_rev == (CPR,) * 6


def _ip(*args: str) -> None:
    subprocess.run(["ip", "link", *args], check=True, capture_output=True)


@pytest.fixture
def pull_vcan():
    """``pull(how)``: delete vcan0 for 3 s and create it again (a USB adapter pulled and put
    back), or take it down for 3 s; vcan0 is up again whatever the test does. Returns when
    vcan0 was surely gone and when it was yet to come up (host clock, as the kernel's receive
    times): between them no frame was received; around them ``ip`` was starting or ending."""
    if CHANNEL != "vcan0":
        pytest.skip("pulls only the virtual vcan0")

    def pull(how: str) -> tuple[float, float]:
        if how == "deleted":
            _ip("del", CHANNEL)
            gone_s = time.time()
            time.sleep(3)
            _ip("add", "dev", CHANNEL, "type", "vcan")
        else:
            _ip("set", CHANNEL, "down")
            gone_s = time.time()
            time.sleep(3)
        up_s = time.time()
        _ip("set", CHANNEL, "up")
        return gone_s, up_s

    yield pull
    if subprocess.run(["ip", "link", "show", CHANNEL], capture_output=True).returncode:
        _ip("add", "dev", CHANNEL, "type", "vcan")
    _ip("set", CHANNEL, "up")


def _lines(stream, into: queue.Queue) -> None:
    for line in stream:
        into.put(line)
    into.put(None)


def _next_line(lines: queue.Queue, deadline_s: float) -> str:
    line = lines.get(timeout=max(deadline_s - time.monotonic(), 0.01))
    assert line is not None, "the command ended"
    return line


@pytest.mark.parametrize("how", ["deleted", "down"])
def test_encoders_streams_again_after_the_adapter_is_pulled(sim, pull_vcan, tmp_path, how):
    config = tmp_path / "arm.toml"
    config.write_text(
        f'[encoders]\ntransport = "can"\n[encoders.can]\ninterface = "socketcan"\n'
        f'channel = "{CHANNEL}"\nsync_rate_hz = 50.0\n'
    )
    argv = [sys.executable, "-m", "armcal", "encoders", "--config", str(config), "--json"]
    with subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=_lines, args=(proc.stdout, lines), daemon=True).start()
        try:
            deadline_s = time.monotonic() + 60
            for _ in range(5):
                assert_coherent_ramp(json.loads(_next_line(lines, deadline_s))["angles_deg"])
            pull_vcan(how)  # the nodes, on their own socket, keep running and reopen it
            while True:
                sample = json.loads(_next_line(lines, deadline_s))
                back = [e for e in sample["events"] if e["kind"] == "lost" and e["end_s"]]
                if back:
                    break
            assert back[0]["message"].startswith("bus back after")
            assert back[0]["end_s"] - back[0]["start_s"] >= 3
            assert sample["fault_counts"]["lost"] == 1
            for _ in range(20):  # exact angles again, each pose from one SYNC
                sample = json.loads(_next_line(lines, deadline_s))
                assert_coherent_ramp(sample["angles_deg"])
            assert sample["fault_counts"]["lost"] == 1 and "open" not in sample["fault_counts"]
        finally:
            proc.terminate()
        err = proc.communicate(timeout=30)[1]
    # A deleted interface goes down first: its first sign may be ENETDOWN ("down or gone").
    assert err.count(f"fault: bus lost: {CHANNEL} ") == 1, err
    assert "Could not access" not in err  # no line per attempt to reopen


def test_acquire_pauses_while_the_adapter_is_pulled_and_loses_no_pose(pull_vcan, tmp_path):
    journal_path = tmp_path / "session.json"
    argv = [sys.executable, "-m", "armcal", "acquire", "--events", "json", "--simulate"]
    argv += ["--transport", "can", "--poses-per-seat", "3", "--journal", str(journal_path)]
    argv += ["--sim-move-s", "0.1", "--sim-hold-s", "0.3", "--sim-transit-s", "0.4"]
    argv += ["--hold-s", "0.15"]
    stderr = (tmp_path / "stderr.txt").open("w+")  # a pipe nobody reads would fill and block
    with stderr, subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=stderr, text=True) as proc:
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=_lines, args=(proc.stdout, lines), daemon=True).start()
        events = []
        deadline_s = time.monotonic() + 450
        while not any(e["event"] == "captured" for e in events):
            line = lines.get(timeout=max(deadline_s - time.monotonic(), 0.01))
            assert line is not None, (tmp_path / "stderr.txt").read_text()
            events.append(json.loads(line))
        gone_s, up_s = pull_vcan("deleted")
        while (line := lines.get(timeout=max(deadline_s - time.monotonic(), 0.01))) is not None:
            events.append(json.loads(line))
        status, err = proc.wait(timeout=30), (tmp_path / "stderr.txt").read_text()
    told = "\n".join(line for line in err.splitlines() if "bus" in line or "SYNC" in line)
    assert status == 0, err[-3000:]
    messages = [e["fault_message"] for e in events if e["event"] == "fault"]
    assert any(m.startswith(f"bus lost: {CHANNEL} ") for m in messages), told
    assert any(m.startswith("bus back after") for m in messages), told
    journal = read_journal(journal_path)
    lost = [(f.incident, f.message, f.start_s, f.end_s) for f in journal.faults if f.kind == "lost"]
    assert len(journal.poses) == 3 and journal.fault_counts["lost"] == 1, (lost, gone_s, up_s)
    # No pose from samples on both sides of the loss, nor from its time: a pose's time is when
    # the kernel received its frames, so one taken while `ip` was starting (a loaded host) is
    # before the loss, and none can hold a sample from while vcan0 was gone.
    for pose in journal.poses:
        window_start_s = pose.timestamp_s - pose.stillness.window_s
        assert pose.timestamp_s <= gone_s or window_start_s >= up_s, (pose, gone_s, up_s)


def _slow_sync(config) -> None:
    """SYNC at 20 Hz: the test nodes are Python on the guest's one slow CPU; at the default
    200 Hz they answer a SYNC after the next one, which no coherence rule can tell from a pose
    one SYNC later (docs/drivers.md, "what this cannot see")."""
    doc = tomllib.loads(config.read_text())
    doc["encoders"]["can"]["sync_rate_hz"] = 20.0
    config.write_text(tomli_w.dumps(doc))


def test_scan_finds_unconfigured_nodes_and_its_config_reads_exact_angles(tmp_path, capsys):
    config = tmp_path / "arm.toml"
    can_argv = ["encoders", "--transport", "can", "--interface", "socketcan", "--channel", CHANNEL]
    with six_encoders("socketcan", CHANNEL, IDS):
        assert cli.main([*can_argv, "--scan", "--write-config", str(config)]) == 0
        out = capsys.readouterr().out
        for node in IDS:
            assert f"serial number 0x650B {1000 + node}" in out
        assert f"resolution {CIA_CPR} counts/rev" in out and "six suitable: 3, 7, 12" in out
        _slow_sync(config)
        assert cli.main(["encoders", "--config", str(config), "--once", "--json"]) == 0
        assert_exact(json.loads(capsys.readouterr().out), IDS)


def test_commission_event_driven_nodes_then_read_exact_angles(tmp_path, capsys):
    can_argv = ["encoders", "--transport", "can", "--interface", "socketcan", "--channel", CHANNEL]
    with six_encoders("socketcan", CHANNEL, IDS, tpdo_type=254) as nodes:
        status = cli.main([*can_argv, "--commission", "--yes"])
        out = capsys.readouterr().out
        assert status == 0 and out.count("commissioned and stored") == 6, out
        for encoder in nodes.encoders.values():
            encoder.boot()  # power cycled: the stored configuration comes back
            assert (encoder.raw(0x1800, 2), encoder.raw(0x1A00, 1)) == (1, 0x60040020)
        config = tmp_path / "arm.toml"
        assert cli.main([*can_argv, "--scan", "--write-config", str(config)]) == 0
        capsys.readouterr()
        _slow_sync(config)
        assert cli.main(["encoders", "--config", str(config), "--once", "--json"]) == 0
        assert_exact(json.loads(capsys.readouterr().out), IDS)
