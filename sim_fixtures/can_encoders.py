"""Six simulated CiA 406 encoder nodes on one python-can bus.

Each node starts pre-operational and sends its boot-up heartbeat, answers NMT, expedited SDO
uploads of 0x6001 (resolution) and 0x650B (serial number), sends its heartbeat, and once
operational answers every SYNC with TPDO1 carrying 0x6004, the position latched from
``motion(t_s)`` at that SYNC (each node a :class:`armcal.sim_fixtures.can_node.SimNode`). Faults
are switched on by methods or a :class:`FaultStep` schedule.
Run on their own thread (:meth:`SimCanEncoders.start`), the nodes outlive their bus: when the
interface goes away (deleted or down) they keep their state and reopen it, as encoders on a
wire keep running when the appliance's adapter is pulled.
"""

from __future__ import annotations

import collections
import contextlib
import random
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import can
import numpy as np

from armcal.drivers import canopen_codec as co
from armcal.drivers.errors import DriverInitError
from armcal.sim_fixtures.can_node import Frame, SimNode
from armcal.sim_fixtures.faults import FaultStep
from armcal.sim_fixtures.readings import degrees_to_counts

Motion = Callable[[float], np.ndarray]

ACTIONS: tuple[str, ...] = (
    "silence",
    "drop",
    "late",
    "truncate",
    "alarm",
    "reboot",
    "error_frame",
    "shuffle",
    "adapter_lost",
)
#: How long a pulled adapter stays away when the step gives no ``duration_s``.
ADAPTER_LOST_S = 3.0


class _FaultPlayer:
    """A fault schedule played on the nodes: each step at its time after ``start``, and, for a
    silence or an alarm with a ``duration_s``, its end."""

    def __init__(self, sim: SimCanEncoders, steps: Sequence[FaultStep]) -> None:
        self._sim = sim
        self.steps = collections.deque(sorted(steps, key=lambda f: f.at_s))
        self._undo: list[tuple[float, str, int]] = []

    def play(self, elapsed_s: float, now_s: float) -> None:
        """Apply the steps due ``elapsed_s`` after start; end the steps whose time is up."""
        while self.steps and elapsed_s >= self.steps[0].at_s:
            self._apply(self.steps.popleft(), now_s)
        for due_s, action, node in [u for u in self._undo if u[0] <= now_s]:
            self._undo.remove((due_s, action, node))
            if action == "silence":
                self._sim.silence(node, False)
            elif action == "alarm":
                self._sim.clear_alarm(node)

    def _apply(self, step: FaultStep, now_s: float) -> None:
        sim = self._sim
        if step.action in ("drop", "late", "truncate"):
            getattr(sim, step.action)(step.node, step.count)
        elif step.action == "error_frame":
            sim.error_frame(bus_off=bool(step.node))
        elif step.action == "shuffle":
            sim.shuffle = True
        elif step.action == "adapter_lost":
            sim.adapter_lost(step.duration_s or ADAPTER_LOST_S)
        elif step.action == "reboot":
            sim.nodes[step.node].boot(sim.heartbeat_period_s)
        else:
            getattr(sim, step.action)(step.node)
        if step.duration_s is not None and step.action in ("silence", "alarm"):
            self._undo.append((now_s + step.duration_s, step.action, step.node))


class SimCanEncoders:
    """Six encoder nodes sharing one bus connection and one thread.

    :param motion: ``motion(t_s)`` -> six sensor readings in degrees, t_s since ``start``.
    :param interface, channel: python-can bus the nodes sit on (``virtual`` by default).
    :param heartbeat_period_s: producer heartbeat time of every node (0: none).
    :param faults: steps applied at their time after ``start``.
    """

    #: Seconds the node thread blocks in ``recv`` before checking timers.
    POLL_S = 0.02
    #: Seconds between attempts to reopen a bus that went away.
    REOPEN_S = 0.2
    #: A SYNC handled later than this fraction of the SYNC period after it went out (by its
    #: bus timestamp) is not answered: the answer could arrive after the next SYNC, which the
    #: driver may send as soon as half a period later.
    LATE_FRACTION = 0.4
    #: A SYNC can follow ours no sooner than half a period later (the driver's own spacing):
    #: before a quarter, none is looked for.
    PEEK_FRACTION = 0.25

    def __init__(
        self,
        motion: Motion,
        *,
        interface: str = "virtual",
        channel: str = "armcal",
        node_ids: Sequence[int] = (1, 2, 3, 4, 5, 6),
        counts_per_rev: int | Sequence[int] = 1 << 19,
        serial_numbers: Sequence[int] | None = None,
        heartbeat_period_s: float = 1.0,
        faults: Sequence[FaultStep] = (),
        **bus_options: Any,
    ) -> None:
        cpr = (
            [counts_per_rev] * len(node_ids) if isinstance(counts_per_rev, int) else counts_per_rev
        )
        serials = serial_numbers or [0x4E430000 + n for n in node_ids]
        self.motion = motion
        self.nodes = {
            n: SimNode(n, c, s, self._send) for n, c, s in zip(node_ids, cpr, serials, strict=True)
        }
        self.heartbeat_period_s = heartbeat_period_s
        self._faults = _FaultPlayer(self, faults)
        self._bus_args = dict(interface=interface, channel=channel, **bus_options)
        self._bus: can.BusABC | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._late_queue: list[Frame] = []
        #: Frames read while looking for the next SYNC, handled before the next receive.
        self._inbox: collections.deque[can.Message] = collections.deque()
        self._t0 = 0.0
        self._lock = threading.Lock()
        #: Shuffle the order of the six TPDOs after each SYNC (a bus never does; tests do).
        self.shuffle = False
        #: SYNC bus timestamp -> counts sent for it, for tests to compare samples with.
        self.answers: collections.OrderedDict[float, tuple[int, ...]] = collections.OrderedDict()
        #: SYNCs received.
        self.syncs_seen = 0
        #: SYNCs whose answers went out after the next SYNC was already on the bus (the
        #: simulation was too slow, as no real encoder is): those poses are lost, rightly.
        self.answered_late = 0
        #: SYNCs not answered because this process handled them too late (see _on_sync).
        self.skipped_late = 0
        #: Answers not sent because the next SYNC came before this process sent them.
        self.cut_short = 0
        self._last_answer_s = 0.0
        self._last_sync_s = 0.0
        self._period_s = 0.0  # the SYNC period, averaged
        self._answers_in_order = False

    # --- life cycle -------------------------------------------------------------------------

    def start_on(self, port: Any) -> SimCanEncoders:
        """Run on a bus someone else drives: ``port.send(message)`` puts a frame on it, and the
        owner calls :meth:`feed` with every frame and at least every ``POLL_S``. No thread
        (the cross-process bus of :mod:`armcal.sim_fixtures.simbus` hosts the nodes this way)."""
        self._bus = port
        self._answers_in_order = True  # the owner feeds one frame at a time: never late
        self._t0 = time.monotonic()
        for node in self.nodes.values():
            node.boot(self.heartbeat_period_s)
        return self

    def feed(self, msg: can.Message | None, now_s: float) -> None:
        """Handle one received frame (or none) and run the timers (heartbeats, fault steps)."""
        with self._lock:
            if msg is not None and not msg.is_error_frame:
                self._handle(msg.arbitration_id, bytes(msg.data), msg.timestamp)
            self._timers(now_s)

    def start(self) -> SimCanEncoders:
        if any(step.action == "adapter_lost" for step in self._faults.steps):
            raise DriverInitError(
                "adapter_lost needs the armcal_sim bus (the nodes host it); on a real interface "
                "pull it yourself (ip link del vcan0)"
            )
        try:
            self._bus = self._open_bus()
        except (can.CanError, OSError, ValueError) as err:
            raise DriverInitError(f"cannot open the simulated nodes' bus: {err}") from err
        self._t0 = time.monotonic()
        self._stop.clear()
        for node in self.nodes.values():
            node.boot(self.heartbeat_period_s)
        self._thread = threading.Thread(target=self._run, name="armcal-sim-can", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the nodes and release the bus; safe to call twice."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None

    def __enter__(self) -> SimCanEncoders:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    # --- fault injection (thread-safe) -------------------------------------------------------

    def silence(self, node: int, on: bool = True) -> None:
        """The node stops (or resumes) sending anything: TPDO, heartbeat, SDO answers."""
        self.nodes[node].silent = on

    @contextlib.contextmanager
    def at_one_sync(self) -> Iterator[None]:
        """Faults switched on inside take effect at the same SYNC: none is handled meanwhile
        (switched on one node at a time, a SYNC could come between two of them)."""
        with self._lock:
            yield

    def drop(self, node: int, count: int = 1) -> None:
        """The node's next ``count`` TPDOs are lost."""
        self.nodes[node].drop += count

    def late(self, node: int, count: int = 1) -> None:
        """The node's next ``count`` TPDOs go out after the following SYNC (too late)."""
        self.nodes[node].late += count

    def truncate(self, node: int, count: int = 1) -> None:
        """The node's next ``count`` TPDOs carry 3 bytes instead of 4."""
        self.nodes[node].truncate += count

    def alarm(self, node: int, error_code: int = 0x5000, error_register: int = 0x01) -> None:
        """The node reports an error by EMCY (default: device hardware); positions continue."""
        self._send(*co.emcy(node, error_code, error_register))

    def clear_alarm(self, node: int) -> None:
        """EMCY 0x0000: the node's errors are gone."""
        self._send(*co.emcy(node, 0, 0))

    def adapter_lost(self, duration_s: float = ADAPTER_LOST_S) -> None:
        """The appliance's adapter is pulled for ``duration_s`` (on the armcal_sim bus that
        hosts these nodes: every connection closed, none accepted); the nodes keep running."""
        pull = getattr(self._bus, "pull", None)
        if pull is None:
            raise DriverInitError("adapter_lost needs the armcal_sim bus")
        pull(duration_s)

    def reboot(self, node: int) -> None:
        """The node resets: boot-up heartbeat, pre-operational until NMT start."""
        with self._lock:
            self.nodes[node].boot(self.heartbeat_period_s)

    def error_frame(self, bus_off: bool = False) -> None:
        """Put an error frame on the bus (a controller problem, or bus-off)."""
        can_id = co.CAN_ERR_BUSOFF if bus_off else 0x004
        data = bytes([0, 0x20 if not bus_off else 0, 0, 0, 0, 0, 0, 0])
        message = can.Message(arbitration_id=can_id, data=data, is_error_frame=True)
        message.is_extended_id = False
        assert self._bus is not None
        self._bus.send(message)

    # --- node behaviour ---------------------------------------------------------------------

    def _open_bus(self) -> can.BusABC:
        ids = [co.NMT_COB_ID, co.SYNC_COB_ID, *(co.SDO_RX_BASE + n for n in self.nodes)]
        filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]
        return can.Bus(can_filters=filters, **self._bus_args)

    def _run(self) -> None:
        while not self._stop.is_set():
            bus = self._bus
            if bus is None:
                self._reopen()
                continue
            try:
                msg = self._inbox.popleft() if self._inbox else bus.recv(self.POLL_S)
            except (can.CanError, OSError):
                self._drop_bus()
                continue
            self.feed(msg, time.monotonic())

    def _drop_bus(self) -> None:
        """The interface went away: close our end; the nodes keep running."""
        bus, self._bus = self._bus, None
        if bus is not None:
            with contextlib.suppress(can.CanError, OSError):
                bus.shutdown()

    def _reopen(self) -> None:
        if self._stop.wait(self.REOPEN_S):
            return
        try:
            self._bus = self._open_bus()
        except (can.CanError, OSError):
            return

    def _handle(self, cob_id: int, data: bytes, timestamp_s: float) -> None:
        if cob_id == co.SYNC_COB_ID:
            self._on_sync(timestamp_s)
        elif cob_id == co.NMT_COB_ID:
            command, target = co.decode_nmt(data)
            for node in self.nodes.values():
                if target in (0, node.node_id):
                    node.on_nmt(command, self.heartbeat_period_s)
        elif cob_id & 0x780 == co.SDO_RX_BASE:
            server = self.nodes.get(cob_id & 0x7F)
            if server is not None:
                server.on_sdo(data)

    def _on_sync(self, timestamp_s: float) -> None:
        self.syncs_seen += 1
        if self._last_answer_s > timestamp_s:
            self.answered_late += 1
        late, self._late_queue = self._late_queue, []
        for frame in late:
            self._send(*frame)
        gap_s, self._last_sync_s = timestamp_s - self._last_sync_s, timestamp_s
        if 0 < gap_s < 1 and not (self._period_s and gap_s > 2 * self._period_s):
            # A gap of more than two periods is a pause (the appliance's adapter was away),
            # not a period: counting it would let late answers through after the return.
            self._period_s = gap_s if not self._period_s else 0.9 * self._period_s + 0.1 * gap_s
        lag_s = time.time() - timestamp_s
        if not self._answers_in_order and lag_s > self.LATE_FRACTION * self._period_s > 0:
            # This process was not scheduled in time: answering now would land after the next
            # SYNC (and shift every later pose by one). A real encoder is never this late.
            self.skipped_late += 1
            return
        angles = self.motion(time.monotonic() - self._t0)
        cprs = [n.counts_per_rev for n in self.nodes.values()]
        counts = degrees_to_counts(angles, cprs)
        self.answers[timestamp_s] = tuple(counts)
        if len(self.answers) > 10000:
            self.answers.popitem(last=False)
        frames: list[Frame] = []
        for node, value in zip(self.nodes.values(), counts, strict=True):
            node.answer(value, frames, self._late_queue)
        if self.shuffle:
            random.shuffle(frames)
        for sent, frame in enumerate(frames):
            if self._next_sync_came(timestamp_s):
                # Descheduled mid-answer: the rest would go out after the next SYNC, into its
                # window. Those nodes miss this SYNC instead (an honest gap, not a mixed pose).
                self.cut_short += len(frames) - sent
                break
            self._send(*frame)
        self._last_answer_s = time.time()

    def _next_sync_came(self, sync_s: float) -> bool:
        """The next SYNC is already waiting to be handled (frames read meanwhile are kept for
        :meth:`_run`). Looked at only once it can have come: a quarter period after ours."""
        if self._answers_in_order or time.time() < sync_s + self.PEEK_FRACTION * self._period_s:
            return False
        try:
            while (msg := self._bus.recv(0) if self._bus is not None else None) is not None:
                self._inbox.append(msg)
        except (can.CanError, OSError):
            return False
        return any(m.arbitration_id == co.SYNC_COB_ID for m in self._inbox)

    def _timers(self, now_s: float) -> None:
        self._faults.play(now_s - self._t0, now_s)
        if not self.heartbeat_period_s:
            return
        for each in self.nodes.values():
            each.beat(now_s, self.heartbeat_period_s)

    def _send(self, cob_id: int, data: bytes) -> None:
        bus = self._bus
        if bus is None:
            return
        message = can.Message(arbitration_id=cob_id, data=data, is_extended_id=False)
        if self._thread is None:  # on a bus someone else drives: its errors are its own
            bus.send(message)
            return
        try:
            bus.send(message)
        except (can.CanError, OSError):
            self._drop_bus()
