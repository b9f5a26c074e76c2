"""The Modbus RTU driver against a simulated encoder line: through pyserial's URL mechanism
(``armsim://``), a real pty, and ``loop://``."""

import itertools
import time

import numpy as np
import pytest
import serial
from encoder_helpers import TIMEOUT_S, no_leaks  # noqa: F401 - autouse fixture

from armcal.drivers import EncoderStatus, open_source, serial_source
from armcal.drivers import modbus_codec as mb
from armcal.drivers.errors import (
    DriverInitError,
    EncoderFaultError,
    EncoderTimeoutError,
    FrameError,
    PortLostError,
)
from armcal.drivers.serial_source import ModbusEncoderSource
from armcal.sim_fixtures import protocol_armsim
from armcal.sim_fixtures.modbus_encoders import (
    WARNING_BIT,
    PtyModbusServer,
    SimModbusLine,
    register_line,
    unregister_line,
)

CPR = 1 << 17
POSE_DEG = np.array([10.0, -20.0, 30.5, -140.25, 179.0, 0.125])
_names = itertools.count()


def still(t_s: float) -> np.ndarray:
    return POSE_DEG


def expected_counts(pose_deg=POSE_DEG, cpr=CPR):
    return tuple(int(c) for c in np.rint(pose_deg / 360 * cpr).astype(int) % cpr)


@pytest.fixture
def armsim():
    """``make(**line_kwargs) -> (line, url)``; lines are registered and removed again."""
    protocol_armsim.install()
    names = []

    def make(**kwargs):
        kwargs.setdefault("counts_per_rev", CPR)
        names.append(f"line{next(_names)}")
        line = SimModbusLine(kwargs.pop("motion", still), **kwargs)
        register_line(names[-1], line)
        return line, f"armsim://{names[-1]}"

    yield make
    for name in names:
        unregister_line(name)
    protocol_armsim.uninstall()


@pytest.fixture
def connect():
    sources = []

    def open_(url, **kwargs):
        kwargs.setdefault("counts_per_rev", CPR)
        kwargs.setdefault("status_offset", 2)
        kwargs.setdefault("alarm_mask", 0x0001)
        kwargs.setdefault("warning_mask", WARNING_BIT)
        sources.append(open_source("serial", port=url, **kwargs))
        return sources[-1]

    yield open_
    for source in sources:
        source.close()


def test_one_sample_polls_all_six_with_poll_times(armsim, connect):
    line, url = armsim()
    source = connect(url, direction=[1, -1, 1, 1, 1, 1], offset_deg=[0, 0, 0, 0, 10, 0])
    sample = source.read(TIMEOUT_S)
    assert sample.counts == expected_counts()
    want = POSE_DEG * [1, -1, 1, 1, 1, 1] + [0, 0, 0, 0, 10, 0]
    want = (want + 180) % 360 - 180
    np.testing.assert_allclose(sample.angles_deg, want, atol=360 / CPR)
    assert sample.poll_start_s <= sample.timestamp_s <= sample.poll_end_s
    assert sample.status == (EncoderStatus.OK,) * 6 and sample.sync_counter is None
    assert line.requests_seen == 6


def test_requests_on_the_wire_and_the_silent_interval(armsim, connect):
    line, url = armsim()
    seen = []
    handle = line.handle

    def spy(request):
        seen.append((time.perf_counter(), request))
        return handle(request)

    line.handle = spy
    source = connect(url)
    source.read(TIMEOUT_S)
    assert seen[0][1] == bytes.fromhex("01 03 00 00 00 03 05 CB")  # 3 registers from 0
    assert [r[0] for _, r in seen] == [1, 2, 3, 4, 5, 6]
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(seen)]
    assert min(gaps) >= mb.silent_interval_s(115200)  # t3.5 = 1.75 ms above 19200 baud


@pytest.mark.parametrize(("width_bits", "word_order"), [(16, "big"), (32, "little")])
def test_width_and_word_order(armsim, connect, width_bits, word_order):
    cpr = 1 << 16 if width_bits == 16 else 1 << 20
    _, url = armsim(counts_per_rev=cpr, width_bits=width_bits, word_order=word_order, register=8)
    source = connect(
        url, counts_per_rev=cpr, width_bits=width_bits, word_order=word_order, register=8
    )
    assert source.read(TIMEOUT_S).counts == expected_counts(cpr=cpr)


@pytest.mark.parametrize(
    ("fault", "kind", "code"),
    [
        ("drop", "EncoderTimeoutError", None),
        ("bad_crc", "FrameError", "crc"),
        ("truncate", "FrameError", "truncated"),
        ("corrupt", "FrameError", None),
        ("exception", "EncoderFaultError", None),
    ],
)
def test_transient_fault_is_reported_and_no_wrong_angle(armsim, connect, fault, kind, code):
    line, url = armsim()
    source = connect(url)
    getattr(line, fault)(4)
    sample = source.read(TIMEOUT_S)
    assert sample.counts == expected_counts()
    (event,) = sample.events
    assert (event.error, event.joint, event.node) == (kind, 4, 4)
    if code:
        assert f"[{code}]" in event.message
    if fault == "exception":
        assert "0x04 (server device failure)" in event.message
    (ended,) = source.read(TIMEOUT_S).events  # the next good read ends that incident
    assert ended.incident == event.incident and ended.end_s is not None
    assert source.read(TIMEOUT_S).events == ()


def test_silent_encoder_times_out_naming_joint_and_address(armsim, connect):
    line, url = armsim(addresses=[1, 2, 3, 4, 5, 17])
    source = connect(url, addresses=[1, 2, 3, 4, 5, 17], response_timeout_s=0.02)
    line.silence(17)
    with pytest.raises(EncoderTimeoutError, match=r"joint 6 \(address 17\)") as err:
        source.read(0.1)
    assert (err.value.joint, err.value.node) == (6, 17)
    line.silence(17, False)
    assert source.read(TIMEOUT_S).counts == expected_counts()
    assert source.fault_counts["silent"] >= 1


def test_alarm_bits_raise_and_warning_bits_flag(armsim, connect):
    line, url = armsim()
    source = connect(url)
    line.alarm(2)
    with pytest.raises(EncoderFaultError, match=r"joint 2 \(address 2\).*alarm bits 0x0001"):
        source.read(0.1)
    line.alarm(2, on=False)
    line.alarm(5, bits=WARNING_BIT)
    sample = source.read(TIMEOUT_S)
    assert sample.status[4] == EncoderStatus.WARNING and sample.counts == expected_counts()


def test_lost_port_is_reported_then_reopened(armsim, connect):
    line, url = armsim()
    source = connect(url, reconnect_interval_s=0.01)
    source.read(TIMEOUT_S)
    line.set_port_lost(True)
    with pytest.raises(PortLostError):
        source.read(0.1)
    line.set_port_lost(False)
    sample = source.read(TIMEOUT_S)
    assert sample.counts == expected_counts()
    assert all(s & EncoderStatus.RECOVERED for s in sample.status)
    assert "PortLostError" in [e.error for e in sample.events]


def test_a_pty_gone_mid_flush_is_a_lost_port_not_a_traceback(armsim, connect, monkeypatch):
    """tcdrain on a pty whose far end closed raises termios.error (EIO), not an OSError."""
    termios = pytest.importorskip("termios")
    _line, url = armsim()
    source = connect(url, reconnect_interval_s=0.01)
    source.read(TIMEOUT_S)

    def gone() -> None:
        raise termios.error(5, "Input/output error")

    monkeypatch.setattr(source._serial, "flush", gone)
    sample = source.read(TIMEOUT_S)  # the port is reopened (a new one, flushing again)
    assert sample.counts == expected_counts()
    assert "PortLostError" in [e.error for e in sample.events]


def test_port_that_cannot_open_is_an_init_error(armsim):
    line, url = armsim()
    line.set_port_lost(True)
    with pytest.raises(DriverInitError, match="unplugged"):
        open_source("serial", port=url, counts_per_rev=CPR)


def test_real_pty_end_to_end():
    line = SimModbusLine(still, counts_per_rev=CPR)
    with (
        PtyModbusServer(line) as server,
        open_source(
            "serial", port=server.path, parity="N", counts_per_rev=CPR, status_offset=2
        ) as source,
    ):
        assert source.read(TIMEOUT_S).counts == expected_counts()
        line.bad_crc(6)
        sample = source.read(TIMEOUT_S)
        assert sample.counts == expected_counts()
        assert [(e.error, e.joint) for e in sample.events] == [("FrameError", 6)]


def test_loop_url_echo_is_a_frame_error_not_a_position():
    # loop:// sends our request back: address 1, function 3, byte count 0 -> a length error.
    source = open_source("serial", port="loop://", counts_per_rev=CPR, status_offset=2)
    with source, pytest.raises(FrameError, match=r"joint 1 \(address 1\).*\[length\]"):
        source.read(0.05)


class _LateLine:
    """A port in front of a simulated line whose encoder at ``late_address`` answers once,
    ``delay_s`` after the request: after the driver's timeout, before its next request ends."""

    def __init__(self, line, late_address, delay_s, timeout_s):
        self.line, self.late_address, self.delay_s = line, late_address, delay_s
        self.timeout = timeout_s
        self._chunks: list[tuple[float, bytes]] = []

    def write(self, data):
        answer = self.line.handle(bytes(data))
        ready_s = time.monotonic()
        if answer and answer[0] == self.late_address:
            ready_s += self.delay_s
            self.late_address = None
        self._chunks.append((ready_s, answer))
        return len(data)

    def read(self, size=1):
        deadline = time.monotonic() + self.timeout
        out = b""
        while len(out) < size:
            ready = [c for c in self._chunks if c[0] <= time.monotonic() and c[1]]
            if ready:
                chunk = ready[0]
                take, rest = chunk[1][: size - len(out)], chunk[1][size - len(out) :]
                out += take
                self._chunks[self._chunks.index(chunk)] = (chunk[0], rest)
                continue
            if time.monotonic() >= deadline:
                break
            time.sleep(0.001)
        return out

    def reset_input_buffer(self):
        now_s = time.monotonic()
        self._chunks = [c for c in self._chunks if c[0] > now_s]

    def flush(self):
        pass

    def close(self):
        pass


def test_a_late_answer_blames_only_the_late_encoder(monkeypatch):
    """Joint 2 answers 15 ms after the 20 ms timeout: it is counted silent once, and its late
    frame is not read as joint 3's answer (which would blame a healthy encoder too)."""
    line = SimModbusLine(still, counts_per_rev=CPR)
    port = _LateLine(line, late_address=2, delay_s=0.035, timeout_s=0.02)
    monkeypatch.setattr(ModbusEncoderSource, "_connect", lambda self: port)
    with ModbusEncoderSource(
        port="fake", counts_per_rev=CPR, response_timeout_s=0.02, status_offset=2
    ) as source:
        sample = source.read(TIMEOUT_S)
        later = source.read(TIMEOUT_S)
    assert later.counts == expected_counts()
    assert [e.kind for e in sample.events] == ["silent"]
    assert sample.events[0].joint == 2
    assert source.fault_counts == {"silent": 1}


def test_a_round_after_an_open_or_a_reopen_holds_no_answer_from_before(monkeypatch):
    """CAN's rule for its windows, for a polling round: an answer left in the port's input
    from before the open (another pose) is not read as this round's joint 1, on the first open
    and after a lost port is reopened."""
    line = SimModbusLine(still, counts_per_rev=CPR)
    earlier = SimModbusLine(lambda t_s: POSE_DEG + 5.0, counts_per_rev=CPR)
    ports: list[_LateLine] = []

    def serial_for_url(url, **kwargs):
        port = _LateLine(line, late_address=None, delay_s=0.0, timeout_s=kwargs["timeout"])
        port._chunks.append((0.0, earlier.handle(mb.read_request(1, 0, 3))))  # in since before
        ports.append(port)
        return port

    monkeypatch.setattr(serial_source.serial, "serial_for_url", serial_for_url)
    with ModbusEncoderSource(
        port="fake", counts_per_rev=CPR, status_offset=2, reconnect_interval_s=0.01
    ) as source:
        first = source.read(TIMEOUT_S)
        assert first.counts == expected_counts() and not first.events

        def unplugged(data):
            raise serial.SerialException("device reports readiness to read but returned no data")

        monkeypatch.setattr(ports[0], "write", unplugged)
        reopened = source.read(TIMEOUT_S)  # the port is reopened: a new one, with its old input
    assert len(ports) == 2 and [e.error for e in reopened.events] == ["PortLostError"]
    assert reopened.counts == expected_counts()
    assert all(s & EncoderStatus.RECOVERED for s in reopened.status)
