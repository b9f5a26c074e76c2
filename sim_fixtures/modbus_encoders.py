"""A simulated Modbus RTU encoder line: six servers answering 0x03 with position and status.

:class:`SimModbusLine` turns request bytes into response bytes (the byte protocol); two
transports carry it: :class:`PtyModbusServer` on a pty (a real tty path for any program) and
the pyserial URL handler ``armsim://NAME`` (``armcal.sim_fixtures.protocol_armsim``) for lines
registered with :func:`register_line`. Holding registers of every server, from ``register``:
the position (16 or 32 bit, word order configurable) then, at ``status_offset``, a status word
whose bit 0 is the alarm bit and bit 1 a warning.
"""

from __future__ import annotations

import contextlib
import os
import random
import select
import tempfile
import threading
import time
import tty
from collections.abc import Callable, Sequence

import numpy as np

from armcal.drivers import modbus_codec as mb
from armcal.sim_fixtures.faults import FaultStep
from armcal.sim_fixtures.readings import degrees_to_counts

Motion = Callable[[float], np.ndarray]

ACTIONS = (
    "silence", "drop", "corrupt", "bad_crc", "truncate", "alarm", "exception", "port_lost"
)  # fmt: skip
ALARM_BIT = 0x0001
WARNING_BIT = 0x0002

_LINES: dict[str, SimModbusLine] = {}


def register_line(name: str, line: SimModbusLine) -> None:
    """Make ``line`` reachable as ``armsim://name`` (add ``sim_fixtures`` to pyserial's
    ``protocol_handler_packages`` too, see :func:`armcal.sim_fixtures.protocol_armsim.install`)."""
    _LINES[name] = line


def unregister_line(name: str) -> None:
    _LINES.pop(name, None)


def lookup_line(name: str) -> SimModbusLine:
    try:
        return _LINES[name]
    except KeyError:
        raise KeyError(f"no simulated line {name!r}; registered: {sorted(_LINES)}") from None


class SimModbusLine:
    """Six Modbus servers on one line, their positions taken from ``motion(t_s)``.

    :param baudrate: when set, answers are held back by the time their bytes and the request's
        would take on a real line of that speed (for the benchmark), else answers are immediate.
    """

    def __init__(
        self,
        motion: Motion,
        *,
        addresses: Sequence[int] = (1, 2, 3, 4, 5, 6),
        counts_per_rev: int | Sequence[int] = 1 << 17,
        register: int = 0,
        width_bits: int = 32,
        word_order: str = "big",
        status_offset: int | None = 2,
        baudrate: int | None = None,
        faults: Sequence[FaultStep] = (),
    ) -> None:
        n = len(addresses)
        self.counts_per_rev = (
            [counts_per_rev] * n if isinstance(counts_per_rev, int) else list(counts_per_rev)
        )
        self.motion = motion
        self.addresses = list(addresses)
        self.register = register
        self.width_bits = width_bits
        self.word_order = word_order
        self.status_offset = status_offset
        self.baudrate = baudrate
        self.faults = sorted(faults, key=lambda f: f.at_s)
        self._undo: list[tuple[float, str, int]] = []
        self._t0 = time.monotonic()
        self._lock = threading.Lock()
        self.silent: set[int] = set()
        self.status = dict.fromkeys(self.addresses, 0)
        self._pending: dict[str, dict[int, int]] = {
            k: {} for k in ("drop", "corrupt", "bad_crc", "truncate", "exception")
        }
        self._port_lost = False
        self.requests_seen = 0

    # --- fault injection --------------------------------------------------------------------

    def silence(self, address: int, on: bool = True) -> None:
        (self.silent.add if on else self.silent.discard)(address)

    def drop(self, address: int, count: int = 1) -> None:
        self._add("drop", address, count)

    def corrupt(self, address: int, count: int = 1) -> None:
        """Next ``count`` answers are random bytes of the right length."""
        self._add("corrupt", address, count)

    def bad_crc(self, address: int, count: int = 1) -> None:
        self._add("bad_crc", address, count)

    def truncate(self, address: int, count: int = 1) -> None:
        self._add("truncate", address, count)

    def exception(self, address: int, count: int = 1) -> None:
        """Next ``count`` answers are exception 0x04 (server device failure)."""
        self._add("exception", address, count)

    def alarm(self, address: int, on: bool = True, bits: int = ALARM_BIT) -> None:
        self.status[address] = bits if on else 0

    @property
    def port_lost(self) -> bool:
        """While True the port is "unplugged": transports fail and refuse to open."""
        self._run_schedule()
        return self._port_lost

    def set_port_lost(self, on: bool = True) -> None:
        self._port_lost = on

    def _add(self, kind: str, address: int, count: int) -> None:
        with self._lock:
            table = self._pending[kind]
            table[address] = table.get(address, 0) + count

    def _take(self, kind: str, address: int) -> bool:
        table = self._pending[kind]
        if table.get(address, 0) > 0:
            table[address] -= 1
            return True
        return False

    # --- protocol ---------------------------------------------------------------------------

    def handle(self, request: bytes) -> bytes:
        """The answer on the line to one request frame (b"" when nobody answers)."""
        self._run_schedule()
        try:
            address, register, count = mb.decode_read_request(request)
        except mb.CodecError:
            return b""  # a server ignores frames it cannot decode
        if address not in self.addresses or address in self.silent:
            return b""
        self.requests_seen += 1
        with self._lock:
            if self._take("drop", address):
                return b""
            if self._take("exception", address):
                return mb.exception_response(address, mb.READ_HOLDING_REGISTERS, 0x04)
            registers = self._registers(address)
            if register < self.register or register + count > self.register + len(registers):
                return mb.exception_response(address, mb.READ_HOLDING_REGISTERS, 0x02)
            start = register - self.register
            frame = mb.read_response(address, registers[start : start + count])
            if self._take("corrupt", address):
                frame = bytes(random.randrange(256) for _ in frame)
            elif self._take("bad_crc", address):
                frame = frame[:-1] + bytes([frame[-1] ^ 0xFF])
            elif self._take("truncate", address):
                frame = frame[: len(frame) // 2]
        return frame

    def line_time_s(self, request: bytes, response: bytes) -> float:
        """Time from the request's first byte to the answer's last on a real line of
        ``baudrate`` (0 when not emulated): both frames' characters plus the server's t3.5."""
        if not self.baudrate:
            return 0.0
        chars_s = (len(request) + len(response)) * 11 / self.baudrate
        return chars_s + mb.silent_interval_s(self.baudrate)

    def _registers(self, address: int) -> list[int]:
        joint = self.addresses.index(address)
        angles = self.motion(time.monotonic() - self._t0)
        counts = degrees_to_counts(angles, self.counts_per_rev)[joint]
        registers = mb.counts_to_registers(counts, self.width_bits, self.word_order)
        if self.status_offset is not None:
            registers += [0] * (self.status_offset + 1 - len(registers))
            registers[self.status_offset] = self.status[address]
        return registers

    def _run_schedule(self) -> None:
        now_s = time.monotonic() - self._t0
        while self.faults and self.faults[0].at_s <= now_s:
            step = self.faults.pop(0)
            if step.action == "port_lost":
                self.set_port_lost(True)
            elif step.action in ("silence", "alarm"):
                getattr(self, step.action)(step.node)
            else:
                getattr(self, step.action)(step.node, step.count)
            if step.duration_s is not None:
                self._undo.append((now_s + step.duration_s, step.action, step.node))
        for undo in [u for u in self._undo if u[0] <= now_s]:
            self._undo.remove(undo)
            _, action, node = undo
            if action == "port_lost":
                self.set_port_lost(False)
            elif action in ("silence", "alarm"):
                getattr(self, action)(node, False)


class RequestFramer:
    """Cuts the byte stream into 8-byte 0x03 requests, resynchronising on a bad CRC.

    A real server frames by the t3.5 silence; every frame this line accepts has one length,
    so framing by length and CRC finds the same frames without timing the bytes.
    """

    def __init__(self, line: SimModbusLine) -> None:
        self.line = line
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[tuple[bytes, bytes]]:
        """Requests completed by ``data``, each with its answer: ``[(request, answer), ...]``."""
        self._buffer += data
        out = []
        while len(self._buffer) >= 8:
            frame = bytes(self._buffer[:8])
            if not mb.crc_ok(frame):
                del self._buffer[0]
                continue
            del self._buffer[:8]
            out.append((frame, self.line.handle(frame)))
        return out


class PtyModbusServer:
    """Serves a :class:`SimModbusLine` on a pty; ``path`` is the tty the driver opens.

    ``path`` is a symlink to the pty (in a private temporary folder), so that the line's
    ``port_lost`` fault can unplug it as a USB adapter would: the pty is closed (the driver's
    reads fail) and the path vanishes (opening fails) until the fault ends and a fresh pty
    appears at the same path.
    """

    def __init__(self, line: SimModbusLine) -> None:
        self.line = line
        self._folder = tempfile.mkdtemp(prefix="armcal-sim-tty-")
        self.path = os.path.join(self._folder, "ttySIM0")
        self._master = self._slave = -1
        self._plug()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="armcal-sim-modbus", daemon=True)

    def _plug(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.symlink(os.ttyname(self._slave), self.path)

    def _unplug(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path)
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._master = self._slave = -1

    def start(self) -> PtyModbusServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the pty; safe to call twice."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self._unplug()
        with contextlib.suppress(OSError):
            os.rmdir(self._folder)

    def __enter__(self) -> PtyModbusServer:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def _run(self) -> None:
        framer = RequestFramer(self.line)
        while not self._stop.is_set():
            lost = self.line.port_lost
            if lost != (self._master < 0):
                (self._unplug if lost else self._plug)()
                framer = RequestFramer(self.line)
            if lost:
                self._stop.wait(0.05)
                continue
            ready, _, _ = select.select([self._master], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                continue  # no reader on the slave side yet
            for request, answer in framer.feed(data):
                delay_s = self.line.line_time_s(request, answer)
                if delay_s:
                    time.sleep(delay_s)
                if answer:
                    os.write(self._master, answer)
