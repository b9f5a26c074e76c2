"""CANopen CiA 406 encoders over python-can: SYNC-triggered TPDO1 positions, six per pose.

One receive thread owns the bus's receive side and dispatches by COB-ID (SYNC echo, TPDO1,
EMCY, heartbeat, SDO answers, error frames); SYNC is produced by python-can's cyclic sender
(the kernel's broadcast manager on SocketCAN) cycling through the counter values 1..overflow.
Coherence is decided by :class:`armcal.drivers.coherence.SyncAssembler`. Errors of the receive
thread are recorded as fault events and raised on the caller's thread by the next ``read``.

When the bus itself goes (the interface deleted as when a USB adapter is pulled, taken down, or
bus-off) the receive thread records one "bus lost" incident, stops SYNC, closes the bus and
reopens it with a backoff; once open it starts the nodes and SYNC again, and the incident ends
("bus back") with the first coherent sample.
"""

from __future__ import annotations

import errno
import itertools
import logging
import os
import queue
import socket
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import can

from armcal.base.errors import ConfigError
from armcal.drivers import canopen_codec as co
from armcal.drivers.base import LOST_PREFIX, Backoff, EncoderSource, EncoderStatus, Sample
from armcal.drivers.coherence import SyncAssembler, Window
from armcal.drivers.config import joint_ids, joint_scaling, positive
from armcal.drivers.errors import (
    BusError,
    DriverError,
    DriverInitError,
    EncoderFaultError,
    EncoderTimeoutError,
    FrameError,
    HostTimingError,
    LinkLostError,
)

log = logging.getLogger(__name__)

#: Seconds the receive thread blocks in ``recv`` before checking heartbeats and stop requests.
RX_POLL_S = 0.05
#: Coherent samples kept for a slow reader before the oldest are dropped (and counted).
SAMPLE_QUEUE_LEN = 4096
#: What a socket on an interface that went away says: deleted (a pulled USB adapter: ENODEV on
#: receive, ENXIO on send) or down (ENETDOWN; a deleted interface goes down first).
LOST_ERRNOS = {errno.ENODEV: "gone", errno.ENXIO: "gone", errno.ENETDOWN: "down or gone"}
#: What to check, by how the bus went.
LOST_HINTS = {
    "gone": "check the adapter's USB plug and `ip link show {channel}`",
    "down or gone": "check the adapter's USB plug and that `ip link show {channel}` says UP",
    "bus-off": "check wiring, termination and bit rate",
}
#: First wait before reopening a lost bus (doubling up to RELINK_MOST_S).
RELINK_FIRST_S = 0.1
RELINK_MOST_S = 2.0
#: Longest run of windows no encoder answered that is held as a late host (s between their
#: SYNCs); longer, the encoders are silent.
HOLD_MOST_S = 0.25


def open_bus(interface: str, channel: str, **options: Any) -> can.BusABC:
    """A python-can bus, or :exc:`DriverInitError` saying which one would not open and why."""
    try:
        return can.Bus(interface=interface, channel=channel, **options)
    except (can.CanError, OSError, ValueError, ImportError) as err:
        raise DriverInitError(
            f"cannot open CAN interface {interface!r} channel {channel!r}: {err}"
        ) from err


class CanEncoderSource(EncoderSource):
    """Six CiA 406 encoders on one CAN bus, read as coherent SYNC-latched poses.

    :param interface: python-can interface name (``socketcan``, ``virtual``, ``pcan``, ...).
    :param channel: python-can channel (``can0``, ``vcan0``, a virtual channel name, ...).
    :param node_ids: CANopen node ID of joints 1..6.
    :param counts_per_rev: one or six resolutions; None reads each encoder's 0x6001 by SDO.
    :param direction: +1 or -1 per joint; :param offset_deg: degrees added after direction.
    :param sync_rate_hz: SYNC rate the appliance produces.
    :param sync_counter_overflow: SYNC counter runs 1..this (2..240); 0 sends SYNC without it.
    :param sync_window_s: drop TPDOs arriving later than this after their SYNC (None: any time
        before the next SYNC).
    :param heartbeat_timeout_s: flag an encoder whose heartbeat is older (0 disables).
    :param sdo_timeout_s: wait for each SDO answer at connect.
    :param start_nodes: send NMT start at connect and to nodes that reboot.
    :param bus_options: further python-can ``Bus`` arguments (``bitrate``, ...), passed through.
    """

    def __init__(
        self,
        *,
        interface: str = "socketcan",
        channel: str = "can0",
        node_ids: Sequence[int] = (1, 2, 3, 4, 5, 6),
        counts_per_rev: int | Sequence[int] | None = None,
        direction: int | Sequence[int] = 1,
        offset_deg: float | Sequence[float] = 0.0,
        sync_rate_hz: float = 200.0,
        sync_counter_overflow: int = co.SYNC_COUNTER_MAX,
        sync_window_s: float | None = None,
        heartbeat_timeout_s: float = 3.0,
        sdo_timeout_s: float = 0.5,
        start_nodes: bool = True,
        **bus_options: Any,
    ) -> None:
        super().__init__(joint_scaling(counts_per_rev or 2, direction, offset_deg))
        self._cpr_configured = counts_per_rev is not None
        self.interface = interface
        self.channel = channel
        self.node_ids = joint_ids("node_ids", node_ids, 1, 127)
        self.sync_rate_hz = positive("sync_rate_hz", sync_rate_hz)
        if sync_counter_overflow and not 2 <= sync_counter_overflow <= co.SYNC_COUNTER_MAX:
            raise ConfigError(f"sync_counter_overflow must be 0 or 2..{co.SYNC_COUNTER_MAX}")
        self.sync_counter_overflow = sync_counter_overflow
        self.sync_window_s = sync_window_s
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.sdo_timeout_s = positive("sdo_timeout_s", sdo_timeout_s)
        self.start_nodes = start_nodes
        self.bus_options = bus_options
        #: Serial numbers (0x650B) read at connect, per joint; None where the node refused.
        self.serial_numbers: tuple[int | None, ...] = (None,) * len(self.node_ids)
        #: SYNC windows not delivered as poses: not coherent, or the first in step after one
        #: that was not (a pose lost on the bus; see armcal.drivers.coherence).
        self.samples_lost = 0
        #: Coherent samples dropped because the reader did not keep up.
        self.samples_overrun = 0
        #: Coherent SYNC windows seen (delivered, overrun or withheld for an alarm).
        self.samples_coherent = 0
        self._joint_of = {n: j + 1 for j, n in enumerate(self.node_ids)}
        self._bus: can.BusABC | None = None
        self._sync_task: Any = None
        self._rx_thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._send_lock = threading.Lock()
        self._backoff = Backoff(RELINK_FIRST_S, RELINK_MOST_S)
        #: The receive thread is to close and reopen the bus (it went away); with the "bus lost"
        #: incident, set and cleared under ``_link_lock`` against the judging of windows.
        self._relink = False
        self._link_lock = threading.Lock()
        self._reset_link_state()

    def _reset_link_state(self) -> None:
        """Forget everything learned on the bus: a reopened source starts afresh."""
        self._samples: queue.Queue[Sample] = queue.Queue(SAMPLE_QUEUE_LEN)
        self._assembler = self._new_assembler()
        self._alarms: dict[int, co.Emcy] = {}
        self._silent: set[int] = set()
        self._recovered: set[int] = set()
        self._last_heartbeat: dict[int, float] = {}
        self._late_heartbeat: set[int] = set()
        self._last_sync_s: float | None = None
        self._sdo_wait: dict[int, tuple[threading.Event, list[bytes]]] = {}
        self._last_bus_error: tuple[float, BusError] | None = None
        self._rx_error: DriverError | None = None
        #: The bus went away and no coherent sample came since: the "bus lost" incident.
        self._lost: LinkLostError | None = None
        #: Windows in a row no encoder answered, judged with the next (see _report_incoherent).
        self._held: list[Window] = []
        #: False until the first coherent window: start-up windows are not faults.
        self._settled = False

    def _new_assembler(self) -> SyncAssembler:
        return SyncAssembler(
            self.node_ids,
            counter_overflow=self.sync_counter_overflow or None,
            sync_window_s=self.sync_window_s,
        )

    # --- hooks ------------------------------------------------------------------------------

    def _open_internal(self) -> None:
        self._reset_link_state()
        self._stop.clear()
        self._relink = False
        self._bus = self._make_bus()
        # A node that never sends a heartbeat is flagged one timeout after connect.
        self._last_heartbeat = dict.fromkeys(self.node_ids, time.time())
        try:
            self._rx_thread = threading.Thread(
                target=self._rx_loop, name=f"armcal-can-rx-{self.channel}", daemon=True
            )
            self._rx_thread.start()
            self._identify_nodes()
            if self.start_nodes:
                for node in self.node_ids:
                    self._send(*co.nmt(co.NMT_START, node))
            self._start_sync()
        except BaseException:
            self._close_internal()
            raise

    def _read_internal(self, timeout_s: float) -> Sample:
        if self._rx_error is not None:
            raise self._rx_error
        try:
            return self._samples.get(timeout=timeout_s)
        except queue.Empty:
            pass
        raise self._why_no_sample(timeout_s)

    def _close_internal(self) -> None:
        self._stop.set()  # first: the receive thread may be reopening the bus and SYNC
        if self._rx_thread is not None:
            self._rx_thread.join()
            self._rx_thread = None
        self._stop_sync()
        self._shutdown_bus()

    # --- connect ------------------------------------------------------------------------------

    def _make_bus(self) -> can.BusABC:
        return open_bus(
            self.interface,
            self.channel,
            can_filters=self._kernel_filters(),
            receive_own_messages=True,
            **self.bus_options,
        )

    def _interface_exists(self) -> bool:
        """False when a SocketCAN interface is known to be absent (no attempt, no log line
        from python-can); True for other interfaces, whose opening will tell."""
        if self.interface != "socketcan":
            return True
        try:
            socket.if_nametoindex(str(self.channel))
        except OSError:
            return False
        return True

    def _stop_sync(self) -> None:
        if self._sync_task is None:
            return
        try:
            self._sync_task.stop()
        except (can.CanError, OSError) as err:  # the kernel dropped it with the interface
            log.debug("stopping SYNC: %s", err)
        thread = getattr(self._sync_task, "thread", None)  # ours; the kernel's has none
        if thread is not None:
            thread.join()
        self._sync_task = None

    def _shutdown_bus(self) -> None:
        if self._bus is None:
            return
        bus, self._bus = self._bus, None
        try:
            bus.shutdown()
        except (can.CanError, OSError) as err:
            log.debug("closing the CAN bus: %s", err)

    def _kernel_filters(self) -> list[dict[str, Any]]:
        """One exact-match filter per COB-ID we listen to: the kernel drops everything else."""
        ids = [co.SYNC_COB_ID]
        for node in self.node_ids:
            ids += [co.TPDO1_BASE + node, co.EMCY_BASE + node, co.HEARTBEAT_BASE + node]
            ids.append(co.SDO_TX_BASE + node)
        return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]

    def _identify_nodes(self) -> None:
        """Read resolution (0x6001) and serial number (0x650B) of every node by SDO."""
        cpr = list(self.scaling.counts_per_rev)
        serials: list[int | None] = []
        for joint, node in enumerate(self.node_ids, start=1):
            resolution = self._sdo_upload_u32(
                node, co.OD_RESOLUTION, required=not self._cpr_configured
            )
            if resolution is not None and self._cpr_configured and resolution != cpr[joint - 1]:
                raise DriverInitError(
                    f"joint {joint} (node {node}) reports {resolution} counts/rev, "
                    f"configured {cpr[joint - 1]}"
                )
            if resolution is not None:
                cpr[joint - 1] = resolution
            serials.append(self._sdo_upload_u32(node, co.OD_SERIAL_NUMBER, required=False))
        self.serial_numbers = tuple(serials)
        self.scaling = joint_scaling(cpr, self.scaling.direction, self.scaling.offset_deg)

    def _sdo_upload_u32(self, node: int, index: int, *, required: bool) -> int | None:
        event, box = threading.Event(), list[bytes]()
        self._sdo_wait[node] = (event, box)
        try:
            self._send(*co.sdo_upload_request(node, index))
            if not event.wait(self.sdo_timeout_s):
                if required:
                    raise EncoderTimeoutError(
                        f"joint {self._joint_of[node]} (node {node}) did not answer the SDO "
                        f"read of 0x{index:04X} within {self.sdo_timeout_s} s",
                        joint=self._joint_of[node],
                        node=node,
                    )
                return None
            value = co.decode_sdo_upload_response(box[0], index, 0)
        except (co.SdoAbort, co.CodecError) as err:
            if required:
                raise DriverInitError(
                    f"joint {self._joint_of[node]} (node {node}): reading 0x{index:04X}: {err}"
                ) from err
            return None
        finally:
            self._sdo_wait.pop(node, None)
        return int.from_bytes(value, "little")

    def _start_sync(self) -> None:
        """SYNC from the interface's own cyclic sender when it has one (SocketCAN's kernel
        broadcast manager, some adapters' hardware), else from a paced thread."""
        if self.sync_counter_overflow:
            frames = [co.sync(c) for c in range(1, self.sync_counter_overflow + 1)]
        else:
            frames = [co.sync()]
        assert self._bus is not None
        period_s = 1.0 / self.sync_rate_hz
        if type(self._bus)._send_periodic_internal is not can.BusABC._send_periodic_internal:
            messages = [
                can.Message(arbitration_id=i, data=d, is_extended_id=False) for i, d in frames
            ]
            try:
                self._sync_task = self._bus.send_periodic(messages, period_s)
                return
            except (can.CanError, OSError) as err:  # e.g. a kernel without can-bcm
                log.warning("no cyclic sender in %s (%s); SYNC from a thread", self.interface, err)
        self._sync_task = _SyncThread(self._send, frames, period_s, self._fault)

    def _send(self, cob_id: int, data: bytes) -> None:
        message = can.Message(arbitration_id=cob_id, data=data, is_extended_id=False)
        try:
            with self._send_lock:
                bus = self._bus
                if bus is None:
                    raise self._lost or LinkLostError(f"{LOST_PREFIX}{self.channel} closed")
                bus.send(message, timeout=0.1)
        except (can.CanError, OSError) as err:
            lost = self._as_lost(err)
            if lost is None:
                raise BusError(f"sending 0x{cob_id:03X} failed: {err}") from err
            self._lose(lost)
            raise lost from err

    # --- a bus that went away -----------------------------------------------------------------

    def _as_lost(self, err: Exception) -> LinkLostError | None:
        """``err`` as a "bus lost" fault when it says the interface went or went down."""
        code = err.error_code if isinstance(err, can.CanError) else getattr(err, "errno", None)
        if code not in LOST_ERRNOS:
            return None
        lost = self._lost_error(LOST_ERRNOS[code], os.strerror(code))
        lost.__cause__ = err
        return lost

    def _lost_error(self, how: str, detail: str) -> LinkLostError:
        hint = LOST_HINTS[how].format(channel=self.channel)
        return LinkLostError(f"{LOST_PREFIX}{self.channel} {how} ({detail}); {hint}")

    def _lose(self, err: LinkLostError) -> None:
        """The bus went: one incident until samples flow again; the receive thread reopens.
        Called by any thread that sees it (receive, SYNC, a caller's send)."""
        with self._link_lock:
            self._relink = True
            lost = self._lost
            if lost is None:
                lost = self._lost = err
                log.warning("%s; reopening", err)
            while True:  # poses queued before the loss are not read as after it
                try:
                    self._samples.get_nowait()
                except queue.Empty:
                    break
        self.record_fault(lost)

    def _reopen_bus(self) -> None:
        """One attempt, after the backoff's wait: close, reopen, start the nodes and SYNC."""
        self._stop_sync()
        with self._send_lock:
            self._shutdown_bus()
        if self._stop.wait(self._backoff.next_s()) or not self._interface_exists():
            return
        try:
            bus = self._make_bus()
        except DriverInitError as err:
            log.debug("reopening: %s", err)
            return
        with self._send_lock:
            self._bus = bus
        with self._link_lock:
            # A fresh start: SYNC counts from 1 again and start-up windows are no faults.
            self._assembler = self._new_assembler()
            self._settled, self._held, self._last_sync_s = False, [], None
            self._silent.clear()
            self._relink = False
        self._last_heartbeat = dict.fromkeys(self.node_ids, time.time())
        self._late_heartbeat.clear()
        try:
            if self.start_nodes:
                for node in self.node_ids:
                    self._send(*co.nmt(co.NMT_START, node))
            self._start_sync()
        except LinkLostError:
            return  # gone again: _send asked for another attempt
        log.info("CAN bus %s reopened", self.channel)

    # --- receive thread ---------------------------------------------------------------------

    def _rx_loop(self) -> None:
        """Receive and dispatch until stopped; a crash is kept and raised by every ``read``."""
        try:
            while not self._stop.is_set():
                if self._relink:
                    self._reopen_bus()
                else:
                    self._rx_once()
        except Exception as err:
            error = BusError(f"CAN receive thread stopped: {err!r}")
            error.__cause__ = err
            error.permanent = True  # raised by every read until the source is reopened
            self._rx_error = error

    def _rx_once(self) -> None:
        assert self._bus is not None
        try:
            msg = self._bus.recv(RX_POLL_S)
        except (can.CanError, OSError) as err:
            if self._stop.is_set():
                return
            lost = self._as_lost(err)
            if lost is not None:
                self._lose(lost)
                return
            self._fault(BusError(f"receiving failed: {err}"))
            self._stop.wait(RX_POLL_S)
            return
        try:
            if msg is not None:
                self._dispatch(msg)
            self._check_heartbeats(time.time())
        except DriverError as err:
            self._fault(err)

    def _fault(self, err: DriverError) -> None:
        """Record a receive-side fault; bus errors are also kept to explain a later timeout."""
        self.record_fault(err)
        if isinstance(err, BusError):
            self._last_bus_error = (time.time(), err)

    def _dispatch(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            text, bus_off = co.describe_error_frame(msg.arbitration_id, bytes(msg.data))
            if bus_off:
                self._lose(self._lost_error("bus-off", text))
            else:
                self._fault(BusError(text))
            return
        cob_id, data, ts = msg.arbitration_id, bytes(msg.data), msg.timestamp
        function, node = cob_id & 0x780, cob_id & 0x7F
        if cob_id == co.SYNC_COB_ID:
            self._on_sync(data, ts)
        elif function == co.TPDO1_BASE:
            self._on_tpdo(node, data, ts)
        elif function == co.EMCY_BASE:
            self._on_emcy(node, data)
        elif function == co.HEARTBEAT_BASE:
            self._on_heartbeat(node, data, ts)
        elif function == co.SDO_TX_BASE and node in self._sdo_wait:
            event, box = self._sdo_wait[node]
            box.append(data)
            event.set()

    def _on_sync(self, data: bytes, timestamp_s: float) -> None:
        try:
            counter = co.decode_sync(data)
        except co.CodecError as err:
            raise BusError(f"another node sends SYNC on this bus: {err}") from err
        self._last_sync_s = time.time()  # host clock: adapters' timestamps need not be epoch
        window = self._assembler.on_sync(counter, timestamp_s)
        if window is not None:
            self._judge(window)

    def _on_tpdo(self, node: int, data: bytes, timestamp_s: float) -> None:
        try:
            self._assembler.on_tpdo(node, co.decode_position(data), timestamp_s)
        except co.CodecError as err:
            self._assembler.mark_bad(node)
            joint = self._joint_of[node]
            raise FrameError(
                f"joint {joint} (node {node}): {err}", code="length", joint=joint, node=node
            ) from err

    def _judge(self, window: Window) -> None:
        with self._link_lock:
            if self._relink:
                return  # the bus went: a window of the old one is not read as after the loss
            self._judge_window(window)

    def _judge_window(self, window: Window) -> None:
        if not window.coherent:
            if self._settled:
                self.samples_lost += 1
                self._report_incoherent(window)
            elif not self._silent or set(window.missing) != set(self.node_ids):
                self._silent = set(window.missing)  # the latest answers; none at all: a late host
            return
        self._settled = True
        if self._lost is not None:  # samples flow again: the next delivered one ends it
            self._lost = None
            self._backoff.reset()
            log.info("CAN bus %s back", self.channel)
        if self._held:
            held, self._held = self._held, []
            self._host_was_late(held)
        for node in [n for n in self._silent if n in window.counts]:
            self._silent.discard(node)
            self._recovered.add(node)
        if not window.trusted:  # the first in step after a gap: an answer may be older
            self.samples_lost += 1
            return
        self.samples_coherent += 1
        if self._alarms:
            return  # withheld: read() raises EncoderFaultError naming the alarm
        counts = tuple(window.counts[n] for n in self.node_ids)
        sample = Sample(
            timestamp_s=window.timestamp_s,
            angles_deg=self.scaling.to_degrees(counts),
            counts=counts,
            status=tuple(self._status(n) for n in self.node_ids),
            sync_counter=window.counter,
        )
        self._recovered.clear()
        try:
            self._samples.put_nowait(sample)
        except queue.Full:
            self._samples.get_nowait()
            self._samples.put_nowait(sample)
            self.samples_overrun += 1

    def _status(self, node: int) -> EncoderStatus:
        status = EncoderStatus.OK
        if node in self._recovered:
            status |= EncoderStatus.RECOVERED
        if node in self._late_heartbeat:
            status |= EncoderStatus.HEARTBEAT_LATE
        return status

    def _report_incoherent(self, window: Window) -> None:
        """One event when nodes fall silent (not one per SYNC), one per window answered late.

        When no encoder answered a SYNC in its window and every one of them answered twice in
        the next (the answers came after the next SYNC), the host was late, not six encoders
        at once: that pair is one host-timing fault with no joint to blame. So a window with
        no answer at all is judged only with the next answered one: windows in a row for up to
        ``HOLD_MOST_S`` are a late host (or lost SYNCs), longer ones a silence. The encoders
        already silent are not expected to answer: while one is, a window none of the others
        answered is held too (a late host during a silence is no second silence).
        """
        held, self._held = self._held, []
        answering = self._answering()
        unanswered = bool(answering) and set(window.missing) >= answering
        unanswered = unanswered and not window.skipped_syncs
        if held:
            if unanswered and window.timestamp_s - held[0].timestamp_s <= HOLD_MOST_S:
                self._held = [*held, window]
                return
            if unanswered:
                self._report_silent(held[0])  # too long for a late host: silent
            elif set(window.duplicated) | set(window.late) >= answering:
                self.record_fault(
                    HostTimingError(
                        f"every encoder's answer to {_syncs(held)} came after SYNC "
                        f"{window.counter}: the host was late (scheduling), not the encoders; "
                        f"{_dropped([*held, window])}"
                    ),
                    held[0].timestamp_s,
                )
                return
            else:
                self._host_was_late(held)
        elif unanswered:
            self._held = [window]
            return
        self._report_silent(window)
        doubled = sorted(window.duplicated | window.late)

        if doubled:
            self.record_fault(
                FrameError(
                    f"{self._names(doubled)} answered SYNC {window.counter} late or twice; "
                    "pose dropped",
                    code="late",
                    **self._one(doubled),
                ),
                window.timestamp_s,
            )
        if window.skipped_syncs:
            self.record_fault(
                HostTimingError(
                    f"{window.skipped_syncs} of our own SYNC(s) after counter {window.counter} "
                    "not seen back: the receiving side fell behind"
                ),
                window.timestamp_s,
            )

    def _host_was_late(self, held: Sequence[Window]) -> None:
        """Windows no encoder answered, for less than ``HOLD_MOST_S``, then answers again: the
        encoders do not all stop at once and come back; the host was late or SYNCs were lost."""
        self.record_fault(
            HostTimingError(
                f"no encoder answered {_syncs(held)}, then they answered again: "
                f"{_were_lost(held)} or the host was late, not the encoders; {_dropped(held)}"
            ),
            held[0].timestamp_s,
        )

    def _answering(self) -> set[int]:
        """The nodes expected to answer a SYNC: those not known to be silent."""
        return set(self.node_ids) - self._silent

    def _report_silent(self, window: Window) -> None:
        newly_silent = [n for n in window.missing if n not in self._silent]
        self._silent.update(window.missing)
        if newly_silent:
            self.record_fault(
                EncoderTimeoutError(
                    f"no answer to SYNC {window.counter} from {self._names(newly_silent)}",
                    **self._one(newly_silent),
                ),
                window.timestamp_s,
            )

    def _names(self, nodes: Sequence[int]) -> str:
        return ", ".join(f"joint {self._joint_of[n]} (node {n})" for n in nodes)

    def _one(self, nodes: Sequence[int]) -> dict[str, int]:
        """``joint`` and ``node`` for an error about exactly one encoder."""
        return {"joint": self._joint_of[nodes[0]], "node": nodes[0]} if len(nodes) == 1 else {}

    def _on_emcy(self, node: int, data: bytes) -> None:
        joint = self._joint_of[node]
        try:
            emcy = co.decode_emcy(data)
        except co.CodecError as err:
            raise FrameError(
                f"joint {joint} (node {node}): {err}", code="length", joint=joint, node=node
            ) from err
        if emcy.is_reset:
            if self._alarms.pop(node, None) is not None:
                self._recovered.add(node)
            return
        self._alarms[node] = emcy
        self.record_fault(self._alarm_error(node, emcy))

    def _alarm_error(self, node: int, emcy: co.Emcy) -> EncoderFaultError:
        joint = self._joint_of[node]
        return EncoderFaultError(
            f"joint {joint} (node {node}): {emcy.describe()}",
            joint=joint,
            node=node,
            error_code=emcy.error_code,
        )

    def _on_heartbeat(self, node: int, data: bytes, timestamp_s: float) -> None:
        self._last_heartbeat[node] = time.time()
        self._late_heartbeat.discard(node)
        state = co.decode_heartbeat(data)
        if state == co.STATE_OPERATIONAL or not self.start_nodes:
            return
        joint = self._joint_of[node]
        if state == co.STATE_BOOTUP:
            self._alarms.pop(node, None)  # a reboot clears the node's errors
            self.record_fault(
                EncoderFaultError(
                    f"joint {joint} (node {node}) rebooted; starting it again",
                    joint=joint,
                    node=node,
                ),
                timestamp_s,
            )
        self._send(*co.nmt(co.NMT_START, node))

    def _check_heartbeats(self, now_s: float) -> None:
        if not self.heartbeat_timeout_s:
            return
        for node, seen_s in self._last_heartbeat.items():
            if node not in self._late_heartbeat and now_s - seen_s > self.heartbeat_timeout_s:
                self._late_heartbeat.add(node)
                joint = self._joint_of[node]
                self.record_fault(
                    EncoderTimeoutError(
                        f"joint {joint} (node {node}): no heartbeat for "
                        f"{self.heartbeat_timeout_s} s",
                        joint=joint,
                        node=node,
                    )
                )

    def _why_no_sample(self, timeout_s: float) -> DriverError:
        """The most specific reason no coherent sample came: alarm, silent node, no SYNC."""
        if self._rx_error is not None:
            return self._rx_error
        if self._lost is not None:
            return self._lost
        if self._alarms:
            node, emcy = next(iter(self._alarms.items()))
            return self._alarm_error(node, emcy)
        if self._silent:
            silent = sorted(self._silent)
            return EncoderTimeoutError(
                f"no answer within {timeout_s:.3g} s from {self._names(silent)}",
                **self._one(silent),
            )
        if self._last_bus_error and time.time() - self._last_bus_error[0] < max(timeout_s, 1):
            return self._last_bus_error[1]
        if self._last_sync_s is None or time.time() - self._last_sync_s > timeout_s:
            if isinstance(self._sync_task, _SyncThread) and self._sync_task.starved(timeout_s):
                return HostTimingError(
                    f"our SYNC thread sent nothing for over {timeout_s:.3g} s: the host did not "
                    "schedule it (overloaded); no encoder and no wiring is to blame"
                )
            return BusError(
                f"our SYNC is not coming back from {self.interface} {self.channel}: "
                "is the interface up and the bus terminated?"
            )
        return EncoderTimeoutError(f"no coherent sample within {timeout_s:.3g} s")


class _SyncThread:
    """SYNC from a thread, never two closer than half a period.

    python-can's software cyclic sender catches up after a late wake-up by sending the missed
    frames back to back; two SYNCs a few microseconds apart would interleave the encoders'
    answers and lose both poses. Here a late SYNC moves the schedule instead: the counter
    stays continuous and only the rate dips.
    """

    #: Least time between two SYNCs, in periods.
    MIN_SPACING = 0.5

    def __init__(
        self,
        send: Callable[[int, bytes], None],
        frames: Sequence[tuple[int, bytes]],
        period_s: float,
        on_error: Callable[[DriverError], None],
    ) -> None:
        self._send, self._frames, self._period_s = send, frames, period_s
        self._on_error = on_error
        #: Host clock of the last SYNC handed to the bus (None before the first).
        self.last_sent_s: float | None = None
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="armcal-can-sync", daemon=True)
        self.thread.start()

    def stop(self) -> None:
        self._stop.set()

    def starved(self, timeout_s: float) -> bool:
        """The next SYNC is overdue by half of ``timeout_s``: the host did not run this thread."""
        last_s = self.last_sent_s
        return last_s is None or time.time() - last_s > self._period_s + 0.5 * timeout_s

    def _run(self) -> None:
        due_s = time.perf_counter()
        for frame in itertools.cycle(self._frames):
            try:
                self._send(*frame)
                self.last_sent_s = time.time()
            except DriverError as err:
                self._on_error(err)
            now_s = time.perf_counter()
            due_s = max(due_s + self._period_s, now_s + self._period_s * self.MIN_SPACING)
            if self._stop.wait(due_s - now_s):
                return


def _syncs(held: Sequence[Window]) -> str:
    """ "SYNC 7", or "SYNCs 7 to 9" for a run of windows."""
    if len(held) == 1:
        return f"SYNC {held[0].counter}"
    return f"SYNCs {held[0].counter} to {held[-1].counter}"


def _dropped(windows: Sequence[Window]) -> str:
    return "pose dropped" if len(windows) == 1 else f"{len(windows)} poses dropped"


def _were_lost(held: Sequence[Window]) -> str:
    return "that SYNC was lost" if len(held) == 1 else "those SYNCs were lost"
