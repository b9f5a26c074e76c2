"""The simulated encoders as a separate device: a child process on a real transport.

Real encoders are separate devices; so are the simulated ones. :class:`SimulatedDevice` starts
:mod:`armcal.sim_fixtures.child` as a child process (``python -P``: the working directory is not
searched, so a folder named ``armcal/`` there cannot shadow the package), hands it its
:class:`SimulatorSettings` as the first JSON line on its stdin, and the driver talks to it over a
real transport: SocketCAN ``vcan0`` where the kernel has
it, otherwise the cross-process bus of :mod:`armcal.sim_fixtures.simbus`, and a pty for Modbus. The
appliance's scheduling, GIL and garbage collector can then no longer make encoders look late.

``armcal simulate-encoders`` runs the same :func:`serve` in the foreground. The child prints one
JSON line when it is ready (backend, driver kwargs, the simulated arm's
true parameters), then reads operator instructions as JSON lines on its stdin and hands each to
its motion's ``instruct(instruction)`` when the motion has one. It exits when its stdin closes:
when the parent closes it, and when the parent dies however it dies (the kernel closes the
pipe), so no simulator outlives the appliance. The parent, on every way out of the ``with``
block (normal end, exception, Ctrl-C), closes that pipe, waits, and kills only if it must.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from armcal.base.errors import DriverError
from armcal.drivers.errors import DriverInitError

#: Seconds the child may take to import, build its arm and open its transport.
START_TIMEOUT_S = 60.0
#: The simulated operator's default move, hold and seat-to-seat times (s), for every way of
#: starting the simulator (``acquire --simulate``, ``simulate-encoders``, ``armcal.api``).
OPERATOR_MOVE_S = 0.25
OPERATOR_HOLD_S = 0.35
OPERATOR_TRANSIT_S = 1.0
#: Seconds the child is given to exit after its stdin closes, then after SIGTERM.
STOP_TIMEOUT_S = 5.0
#: Encoder resolution of the simulated encoders (counts per revolution).
SIM_COUNTS_PER_REV = 1 << 19


@dataclass(frozen=True)
class SimulatorSettings:
    """Everything the simulated encoders need, as plain data (JSON to the child process).

    :param transport: ``"can"`` or ``"serial"``.
    :param seats, lengths_mm, profile_path, seed: the simulated arm and where its seats are
        (``lengths_mm``: ``(seat, seat, mm)`` places seat pairs a bar apart).
    :param poses_per_seat, move_s, hold_s, transit_s: the simulated operator's motion.
    :param faults_path: a fault schedule for the simulator (``sim_fixtures/faults.py``).
    :param counts_per_rev: resolution of every encoder.
    :param interface, channel: CAN only: where the nodes sit (default: ``socketcan vcan0``
        where it exists, else an ``armcal_sim`` bus on a fresh socket).
    :param baudrate: serial only: answers held back as a line of this speed would (0: at once).
    :param duration_s: stop after this many seconds (None: until stopped).
    """

    transport: str = "can"
    seats: tuple[str, ...] = ("A",)
    poses_per_seat: int = 40
    lengths_mm: tuple[tuple[str, str, float], ...] = ()
    profile_path: str | None = None
    seed: int = 0
    move_s: float = OPERATOR_MOVE_S
    hold_s: float = OPERATOR_HOLD_S
    transit_s: float = OPERATOR_TRANSIT_S
    faults_path: str | None = None
    counts_per_rev: int = SIM_COUNTS_PER_REV
    interface: str | None = None
    channel: str | None = None
    baudrate: int = 0
    duration_s: float | None = None

    def to_json(self) -> str:
        """One line of JSON, paths made absolute (the child may run elsewhere)."""
        doc = asdict(self)
        for key in ("profile_path", "faults_path"):
            if doc[key] is not None:
                doc[key] = os.path.abspath(doc[key])
        return json.dumps(doc)

    @classmethod
    def from_json(cls, line: str) -> SimulatorSettings:
        doc = json.loads(line)
        doc["seats"] = tuple(doc["seats"])
        doc["lengths_mm"] = tuple((str(a), str(b), float(mm)) for a, b, mm in doc["lengths_mm"])
        return cls(**doc)

    def bars(self) -> dict[tuple[str, str], float]:
        return {(a, b): mm for a, b, mm in self.lengths_mm}


#: Seconds the driver is given for each answer of the simulated Modbus line (the driver's own
#: default, 50 ms, is a real encoder's). The pty's bytes are carried between the two ends by a
#: kernel worker the host schedules like any process, whatever the simulator's own priority:
#: with two busy loops and three readers on this 2-core host, a poll took up to 0.18 s.
PTY_RESPONSE_TIMEOUT_S = 0.5
#: SYNC rate the driver is given for the simulated nodes on a kernel bus (``vcan0``); on the
#: armcal_sim bus the nodes answer in order whatever the rate, and the driver's default holds.
KERNEL_BUS_SYNC_HZ = 50.0


def vcan_available(channel: str = "vcan0") -> bool:
    """Whether this kernel has the SocketCAN interface ``channel`` up."""
    try:
        with socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as sock:
            sock.bind((channel,))
    except (OSError, AttributeError):
        return False
    return True


class SimulatedDevice:
    """Context manager: the simulated encoders running in a child process.

    ``settings`` are handed to the child as they are (the command line's options, or
    :func:`armcal.api.simulated_source`'s, build them once).

    Inside the block: ``backend`` and ``driver_kwargs`` (for :func:`armcal.drivers.open_source`),
    ``truth`` (the arm's true parameters, (27,)), ``pid``, and :meth:`tell_operator`.

    :raises DriverInitError: the child did not start (its messages are on stderr).
    """

    def __init__(self, settings: SimulatorSettings) -> None:
        _schedule(settings.transport, settings.faults_path)  # a bad file: bad input, here
        self.settings = settings
        self.backend = ""
        self.driver_kwargs: dict[str, Any] = {}
        self.truth = np.zeros(0)
        self._process: subprocess.Popen[str] | None = None
        self._stdin_lock = threading.Lock()

    @property
    def pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    def __enter__(self) -> SimulatedDevice:
        # Its own session: a Ctrl-C in the terminal reaches the appliance, which then stops
        # the child in order, instead of both at once.
        self._process = subprocess.Popen(
            [sys.executable, "-P", "-m", "armcal.sim_fixtures.child"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        try:
            self.tell_operator_line(self.settings.to_json())
            ready = self._wait_ready()
        except BaseException:
            self.close()
            raise
        self.backend = str(ready["backend"])
        self.driver_kwargs = dict(ready["driver_kwargs"])
        self.truth = np.asarray(ready["truth"], dtype=float)
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def tell_operator(self, instruction: Mapping[str, object]) -> None:
        """Send one instruction to the simulated operator (a JSON line on the child's stdin).

        :raises DriverError: the simulator is not running.
        """
        self.tell_operator_line(json.dumps(dict(instruction)))

    def tell_operator_line(self, line: str) -> None:
        """Write one line to the child's stdin (the settings first, then instructions)."""
        process = self._process
        if process is None or process.stdin is None or process.poll() is not None:
            raise DriverError("the simulated encoders are not running")
        try:
            with self._stdin_lock:
                process.stdin.write(line + "\n")
                process.stdin.flush()
        except (BrokenPipeError, ValueError) as err:
            raise DriverError("the simulated encoders are not running") from err

    def close(self) -> None:
        """Stop and reap the child: close its stdin, wait, then SIGTERM, then SIGKILL."""
        process, self._process = self._process, None
        if process is None:
            return
        with contextlib.suppress(OSError, ValueError), self._stdin_lock:
            assert process.stdin is not None
            process.stdin.close()
        try:
            process.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.terminate()
            try:
                process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        finally:
            if process.stdout is not None:
                process.stdout.close()

    def _wait_ready(self) -> dict[str, Any]:
        assert self._process is not None and self._process.stdout is not None
        stdout = self._process.stdout
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            readable, _, _ = select.select([stdout], [], [], 0.2)
            if readable:
                line = stdout.readline()
                if not line:
                    break
                return dict(json.loads(line))
            if self._process.poll() is not None:
                break
        status = self._process.poll()
        why = f"exited with status {status}" if status is not None else "did not get ready"
        raise DriverInitError(
            f"the simulated encoders (--transport {self.settings.transport}) {why}; "
            "their messages are above"
        )


def _schedule(transport: str, path: str | None) -> list[Any]:
    """The fault schedule at ``path`` for ``transport``'s simulator (none without a path).

    :raises ConfigError, DataFileError: the schedule is malformed.
    """
    if path is None:
        return []
    from armcal.sim_fixtures.faults import load_schedule

    if transport == "can":
        from armcal.sim_fixtures.can_encoders import ACTIONS
    else:
        from armcal.sim_fixtures.modbus_encoders import ACTIONS
    return load_schedule(path, ACTIONS)


# --- running the simulated encoders (the child, and armcal simulate-encoders) -------------


def serve(settings: SimulatorSettings, *, ready_json: bool = False) -> int:
    """Run the simulated encoders until stopped (Ctrl-C, SIGTERM, ``duration_s``, or, with
    ``ready_json``, the end of stdin).

    With ``ready_json`` the connection is printed as one JSON line and operator instructions are
    read as JSON lines on stdin (the child of :class:`SimulatedDevice`); without, the
    ``armcal encoders ...`` line that reads them (a user's ``armcal simulate-encoders``).
    """
    from armcal.calib.profile import load_profile
    from armcal.sim_fixtures.motion import multi_seat_motion

    motion, truth = multi_seat_motion(
        list(settings.seats),
        seed=settings.seed,
        profile=load_profile(settings.profile_path),
        lengths_mm=settings.bars(),
        keyframes=settings.poses_per_seat + 2 + settings.poses_per_seat // 10,
        move_s=settings.move_s,
        hold_s=settings.hold_s,
        transit_s=settings.transit_s,
    )
    realtime = _realtime_priority()  # before any thread starts: they inherit it
    start = _serve_can if settings.transport == "can" else _serve_serial
    with start(settings, motion) as (backend, kwargs, description):
        if ready_json:
            ready = {"backend": backend, "driver_kwargs": kwargs, "truth": truth.tolist()}
            print(json.dumps(ready), flush=True)
            _follow_until_closed(motion, settings.duration_s)
        else:
            print(_connect_line(backend, kwargs), flush=True)
            if not realtime:
                description += " (normal priority: under load answers may come late)"
            print(f"{description}; Ctrl-C stops", file=sys.stderr, flush=True)
            _wait(settings.duration_s)
    return 0


def _follow_until_closed(motion: Any, duration_s: float | None) -> None:
    """Follow the instructions on stdin until it closes, ``duration_s`` ends, or Ctrl-C/SIGTERM
    (the command line turns SIGTERM into ``KeyboardInterrupt``)."""
    closed = threading.Event()

    def follow() -> None:
        _follow_instructions(motion, sys.stdin)
        closed.set()

    threading.Thread(target=follow, name="armcal-sim-stdin", daemon=True).start()
    with contextlib.suppress(KeyboardInterrupt):
        closed.wait(duration_s)


def _realtime_priority() -> bool:
    """Run the simulated encoders at a real-time priority where allowed (root, CAP_SYS_NICE).

    Real encoders answer a SYNC within microseconds whatever the host does; a simulator is a
    process the host schedules. SCHED_FIFO (priority 10) lets it answer before the host's other
    work, as hardware would. The simulator sleeps between frames, so it takes little CPU.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    except (AttributeError, OSError):
        return False
    return True


@contextlib.contextmanager
def _serve_can(
    settings: SimulatorSettings, motion: Any
) -> Iterator[tuple[str, dict[str, Any], str]]:
    from armcal.sim_fixtures.can_encoders import SimCanEncoders
    from armcal.sim_fixtures.simbus import SimBusHub

    interface = settings.interface or ("socketcan" if vcan_available() else "armcal_sim")
    with contextlib.ExitStack() as stack:
        channel = settings.channel
        if interface == "armcal_sim" and channel is None:
            folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="armcal-sim-"))
            channel = str(Path(folder) / "bus.sock")
        channel = channel or "vcan0"
        sim = SimCanEncoders(
            motion,
            interface=interface,
            channel=channel,
            counts_per_rev=settings.counts_per_rev,
            faults=_schedule("can", settings.faults_path),
        )
        if interface == "armcal_sim" and not _hub_answers(channel):
            stack.enter_context(SimBusHub(channel, nodes=sim))  # the nodes live on the bus
        else:
            stack.enter_context(sim)
        description = (
            f"simulating 6 CiA 406 encoders, nodes {list(sim.nodes)}, on {interface} {channel}"
        )
        kwargs: dict[str, Any] = {"interface": interface, "channel": channel}
        if interface != "armcal_sim":
            # The nodes are Python on this host, each SYNC answered by six sends that compete
            # with the driver for the CPU: at 200 Hz (5 ms) a loaded host cuts answers short.
            kwargs["sync_rate_hz"] = KERNEL_BUS_SYNC_HZ
        yield "can", kwargs, description


def _hub_answers(path: str) -> bool:
    """Whether an armcal_sim bus already runs at ``path`` (then the nodes join it)."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET) as probe:
        try:
            probe.connect(path)
        except OSError:
            return False
    return True


@contextlib.contextmanager
def _serve_serial(
    settings: SimulatorSettings, motion: Any
) -> Iterator[tuple[str, dict[str, Any], str]]:
    from armcal.sim_fixtures.modbus_encoders import PtyModbusServer, SimModbusLine

    line = SimModbusLine(
        motion,
        counts_per_rev=settings.counts_per_rev,
        baudrate=settings.baudrate or None,
        faults=_schedule("serial", settings.faults_path),
    )
    with PtyModbusServer(line) as server:
        kwargs: dict[str, Any] = {
            "port": server.path,
            "parity": "N",  # a pty has no parity
            "counts_per_rev": settings.counts_per_rev,
            "status_offset": line.status_offset,
            "response_timeout_s": PTY_RESPONSE_TIMEOUT_S,
        }
        if settings.baudrate:
            kwargs["baudrate"] = settings.baudrate
        description = (
            f"simulating 6 Modbus RTU encoders, addresses {line.addresses}, position at "
            f"register {line.register} (32 bit), status at {line.status_offset}, on {server.path}"
        )
        yield "serial", kwargs, description


def _connect_line(backend: str, kwargs: Mapping[str, Any]) -> str:
    """The ``armcal encoders`` command that reads these simulated encoders."""
    if backend == "can":
        return (
            f"armcal encoders --transport can --interface {kwargs['interface']} "
            f"--channel {kwargs['channel']}"
        )
    line = (
        f"armcal encoders --transport serial --port {kwargs['port']} "
        f"--counts-per-rev {kwargs['counts_per_rev']} --parity {kwargs['parity']} "
        f"--response-timeout-s {kwargs['response_timeout_s']:g}"
    )
    return line + (f" --baudrate {kwargs['baudrate']}" if "baudrate" in kwargs else "")


def _follow_instructions(motion: Any, lines: Iterable[str]) -> None:
    """Hand each JSON line to ``motion.instruct`` (when it has one); return at the end."""
    instruct = getattr(motion, "instruct", None)
    for line in lines:
        if not line.strip():
            continue
        try:
            instruction = json.loads(line)
        except json.JSONDecodeError as err:
            print(f"simulate-encoders: not a JSON instruction: {err}", file=sys.stderr)
            continue
        if instruct is not None and isinstance(instruction, dict):
            instruct(instruction)


def _wait(duration_s: float | None) -> None:
    """Block until the duration ends or Ctrl-C."""
    try:
        threading.Event().wait(duration_s)
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
