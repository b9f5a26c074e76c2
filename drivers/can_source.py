"""CANopen CiA 406 encoders over python-can: SYNC-triggered TPDO1 positions, six per pose.

One receive thread owns the bus's receive side and dispatches by COB-ID (SYNC echo, TPDO1,
EMCY, heartbeat, SDO answers, error frames); SYNC is produced by python-can's cyclic sender
(the kernel's broadcast manager on SocketCAN) cycling through the counter values 1..overflow.
Coherence is decided by :class:`armcal.drivers.coherence.SyncAssembler`, in the pose path
(:mod:`armcal.drivers.can_poses`); every frame goes out through one :class:`CanPort`. Errors of
the receive thread are recorded as fault events and raised on the caller's thread by the next
``read``.

When the bus itself goes (the interface deleted as when a USB adapter is pulled, taken down, or
bus-off) the receive thread records one "bus lost" incident, stops SYNC, closes the bus and
reopens it with a backoff; once open it starts the nodes and SYNC again, and the incident ends
("bus back") with the first coherent sample.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Sequence
from typing import Any

import can

from armcal.base.errors import ConfigError
from armcal.drivers import canopen_codec as co
from armcal.drivers.alarms import AlarmBook
from armcal.drivers.attribution import Attribution
from armcal.drivers.base import EncoderSource, Sample
from armcal.drivers.can_port import CanPort
from armcal.drivers.can_poses import PoseStream
from armcal.drivers.config import joint_ids, joint_scaling, positive
from armcal.drivers.errors import (
    BusError,
    DriverError,
    DriverInitError,
    EncoderTimeoutError,
    HostTimingError,
    LinkLostError,
)
from armcal.drivers.heartbeat import HeartbeatWatch
from armcal.drivers.link import LinkKeeper
from armcal.drivers.nmt import NmtMaster
from armcal.drivers.sdo import SdoReader
from armcal.drivers.sync_producer import SyncProducer

log = logging.getLogger(__name__)

#: Seconds the receive thread blocks in ``recv`` before checking heartbeats and stop requests.
RX_POLL_S = 0.05
#: Coherent samples kept for a slow reader before the oldest are dropped (and counted).
SAMPLE_QUEUE_LEN = 4096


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
        self._joint_of = {n: j + 1 for j, n in enumerate(self.node_ids)}
        self._attribution = Attribution(self.node_ids, self.record_fault)
        self._alarms = AlarmBook(self._joint_of, self.record_fault)
        self._heartbeats = HeartbeatWatch(self._joint_of, heartbeat_timeout_s, self.record_fault)
        self._samples: queue.Queue[Sample] = queue.Queue(SAMPLE_QUEUE_LEN)
        self._link = LinkKeeper(self.channel, self.record_fault, self._drain)
        self._poses = PoseStream(
            self._joint_of,
            counter_overflow=self.sync_counter_overflow,
            sync_window_s=self.sync_window_s,
            attribution=self._attribution,
            link=self._link,
            alarms=self._alarms,
            heartbeats=self._heartbeats,
            scaling=lambda: self.scaling,
            samples=self._samples,
        )
        self._port = CanPort(self.interface, self.channel, self._link)
        self._sdo = SdoReader(self._port.send, self._joint_of, self.sdo_timeout_s)
        self._nmt = NmtMaster(
            self._joint_of, self._port.send, self._alarms, self.record_fault, enabled=start_nodes
        )
        self._sync = SyncProducer(
            self.sync_rate_hz, self.sync_counter_overflow, self._port.send, self._fault
        )
        self._rx_thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._reset_link_state()

    def _reset_link_state(self) -> None:
        """Forget everything learned on the bus: a reopened source starts afresh."""
        self._drain()
        self._poses.restart()
        self._alarms.reset()
        self._last_bus_error: tuple[float, BusError] | None = None
        self._rx_error: DriverError | None = None

    @property
    def samples_lost(self) -> int:
        """SYNC windows not delivered as poses: not coherent, or the first in step after one
        that was not (a pose lost on the bus; see :mod:`armcal.drivers.coherence`)."""
        return self._attribution.windows_lost

    @property
    def samples_overrun(self) -> int:
        """Coherent samples dropped because the reader did not keep up."""
        return self._poses.overrun

    @property
    def samples_coherent(self) -> int:
        """Coherent SYNC windows seen (delivered, overrun or withheld for an alarm)."""
        return self._poses.coherent

    # --- hooks ------------------------------------------------------------------------------

    def _open_internal(self) -> None:
        self._reset_link_state()
        self._stop.clear()
        self._link.reset()
        bus = self._make_bus()
        self._port.attach(bus)
        self._heartbeats.restart(time.time())
        try:
            self._rx_thread = threading.Thread(
                target=self._rx_loop, name=f"armcal-can-rx-{self.channel}", daemon=True
            )
            self._rx_thread.start()
            self._identify_nodes()
            self._nmt.start_all()
            self._sync.start(bus, self.interface)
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
        self._sync.stop()
        self._port.close()

    # --- connect ------------------------------------------------------------------------------

    def _make_bus(self) -> can.BusABC:
        return open_bus(
            self.interface,
            self.channel,
            can_filters=self._kernel_filters(),
            receive_own_messages=True,
            **self.bus_options,
        )

    def _kernel_filters(self) -> list[dict[str, Any]]:
        """One exact-match filter per COB-ID we listen to: the kernel drops everything else."""
        ids = [co.SYNC_COB_ID]
        for node in self.node_ids:
            ids += [co.TPDO1_BASE + node, co.EMCY_BASE + node, co.HEARTBEAT_BASE + node]
            ids.append(co.SDO_TX_BASE + node)
        return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]

    def _identify_nodes(self) -> None:
        """Read resolution (0x6001) and serial number (0x650B) of every node by SDO."""
        cpr, self.serial_numbers = self._sdo.identify(
            self.node_ids, self.scaling.counts_per_rev, configured=self._cpr_configured
        )
        self.scaling = joint_scaling(cpr, self.scaling.direction, self.scaling.offset_deg)

    # --- a bus that went away -----------------------------------------------------------------

    def _drain(self) -> None:
        """Poses queued before the loss are not read as after it."""
        while True:
            try:
                self._samples.get_nowait()
            except queue.Empty:
                return

    def _reopen_bus(self) -> None:
        """One attempt, after the backoff's wait: close, reopen, start the nodes and SYNC."""
        self._sync.stop()
        self._port.close()
        if self._stop.wait(self._link.backoff.next_s()) or not self._port.exists():
            return
        try:
            bus = self._make_bus()
        except DriverInitError as err:
            log.debug("reopening: %s", err)
            return
        self._port.attach(bus)
        with self._link.lock:
            self._poses.restart()
            self._link.relinking = False
        self._heartbeats.restart(time.time())
        try:
            self._nmt.start_all()
            self._sync.start(bus, self.interface)
        except LinkLostError:
            return  # gone again: the failed send asked for another attempt
        log.info("CAN bus %s reopened", self.channel)

    # --- receive thread ---------------------------------------------------------------------

    def _rx_loop(self) -> None:
        """Receive and dispatch until stopped; a crash is kept and raised by every ``read``."""
        try:
            while not self._stop.is_set():
                if self._link.relinking:
                    self._reopen_bus()
                else:
                    self._rx_once()
        except Exception as err:
            error = BusError(f"CAN receive thread stopped: {err!r}")
            error.__cause__ = err
            error.permanent = True  # raised by every read until the source is reopened
            self._rx_error = error

    def _rx_once(self) -> None:
        bus = self._port.bus
        assert bus is not None
        try:
            msg = bus.recv(RX_POLL_S)
        except (can.CanError, OSError) as err:
            if self._stop.is_set():
                return
            lost = self._link.as_lost(err)
            if lost is not None:
                self._link.lose(lost)
                return
            self._fault(BusError(f"receiving failed: {err}"))
            self._stop.wait(RX_POLL_S)
            return
        try:
            if msg is not None:
                self._dispatch(msg)
            self._heartbeats.check(time.time())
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
                self._link.lose(self._link.lost_error("bus-off", text))
            else:
                self._fault(BusError(text))
            return
        cob_id, data, ts = msg.arbitration_id, bytes(msg.data), msg.timestamp
        function, node = cob_id & 0x780, cob_id & 0x7F
        if cob_id == co.SYNC_COB_ID:
            self._poses.on_sync(data, ts)
        elif function == co.TPDO1_BASE:
            self._poses.on_tpdo(node, data, ts)
        elif function == co.EMCY_BASE:
            if self._alarms.on_emcy(node, data):
                self._attribution.recovered.add(node)
        elif function == co.HEARTBEAT_BASE:
            self._heartbeats.seen(node, time.time())
            self._nmt.on_heartbeat(node, data, ts)
        elif function == co.SDO_TX_BASE:
            self._sdo.on_answer(node, data)

    def _why_no_sample(self, timeout_s: float) -> DriverError:
        """The most specific reason no coherent sample came: alarm, silent node, no SYNC."""
        if self._rx_error is not None:
            return self._rx_error
        if self._link.lost is not None:
            return self._link.lost
        if self._alarms:
            return self._alarms.first()
        if self._attribution.silent:
            silent = sorted(self._attribution.silent)
            return EncoderTimeoutError(
                f"no answer within {timeout_s:.3g} s from {self._attribution.names(silent)}",
                **self._attribution.one(silent),
            )
        if self._last_bus_error and time.time() - self._last_bus_error[0] < max(timeout_s, 1):
            return self._last_bus_error[1]
        last_sync_s = self._poses.last_sync_s
        if last_sync_s is None or time.time() - last_sync_s > timeout_s:
            if self._sync.starved(timeout_s):
                return HostTimingError(
                    f"our SYNC thread sent nothing for over {timeout_s:.3g} s: the host did not "
                    "schedule it (overloaded); no encoder and no wiring is to blame"
                )
            return BusError(
                f"our SYNC is not coming back from {self.interface} {self.channel}: "
                "is the interface up and the bus terminated?"
            )
        return EncoderTimeoutError(f"no coherent sample within {timeout_s:.3g} s")
