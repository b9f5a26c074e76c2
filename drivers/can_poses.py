"""The receive thread's pose path: SYNC echoes and TPDO1 positions into SYNC windows, each
judged, the coherent ones queued as samples for ``read``.

:class:`armcal.drivers.can_source.CanEncoderSource` dispatches the frames here and holds the
bus; everything here runs on its receive thread, except :meth:`PoseStream.restart`, called while
that thread does not judge (at open, or under the link's lock at a reopen).
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable, Mapping

from armcal.drivers import canopen_codec as co
from armcal.drivers.alarms import AlarmBook
from armcal.drivers.attribution import Attribution
from armcal.drivers.base import EncoderStatus, JointScaling, Sample
from armcal.drivers.coherence import SyncAssembler, Window
from armcal.drivers.errors import BusError, FrameError
from armcal.drivers.heartbeat import HeartbeatWatch
from armcal.drivers.link import LinkKeeper


class PoseStream:
    """Assembles, judges and queues the poses of one bus.

    :param joint_of: the joint (1..6) of each node ID, in joint order (a sample's order).
    :param counter_overflow: SYNC counter runs 1..this; 0: SYNC without a counter.
    :param sync_window_s: drop TPDOs later than this after their SYNC (None: any time before
        the next SYNC).
    :param link: a window closed while the bus is being reopened is not judged; a coherent one
        ends a "bus lost" incident.
    :param alarms: while one is in force, coherent poses are withheld.
    :param heartbeats: a node late there is ``HEARTBEAT_LATE`` in the samples' status.
    :param scaling: the source's scaling now (read again per sample: it is set by SDO at open).
    :param samples: where coherent samples go; the oldest is dropped (and counted) when full.
    """

    def __init__(
        self,
        joint_of: Mapping[int, int],
        *,
        counter_overflow: int,
        sync_window_s: float | None,
        attribution: Attribution,
        link: LinkKeeper,
        alarms: AlarmBook,
        heartbeats: HeartbeatWatch,
        scaling: Callable[[], JointScaling],
        samples: queue.Queue[Sample],
    ) -> None:
        self._joint_of = joint_of
        self.node_ids = tuple(joint_of)
        self._counter_overflow, self._sync_window_s = counter_overflow, sync_window_s
        self._attribution, self._link = attribution, link
        self._alarms, self._heartbeats = alarms, heartbeats
        self._scaling, self._samples = scaling, samples
        #: Coherent samples dropped because the reader did not keep up.
        self.overrun = 0
        #: Coherent SYNC windows seen (delivered, overrun or withheld for an alarm).
        self.coherent = 0
        self.restart()

    def restart(self) -> None:
        """A fresh bus: SYNC counts from 1 again and start-up windows are no faults."""
        self._assembler = SyncAssembler(
            self.node_ids,
            counter_overflow=self._counter_overflow or None,
            sync_window_s=self._sync_window_s,
        )
        self._attribution.restart()
        #: Host clock of the last SYNC echo (None since the restart).
        self.last_sync_s: float | None = None

    def on_sync(self, data: bytes, timestamp_s: float) -> None:
        """Our SYNC, seen back: it closes a window, judged.

        :raises BusError: the frame is not our SYNC (another node sends SYNC).
        """
        try:
            counter = co.decode_sync(data)
        except co.CodecError as err:
            raise BusError(f"another node sends SYNC on this bus: {err}") from err
        self.last_sync_s = time.time()  # host clock: adapters' timestamps need not be epoch
        window = self._assembler.on_sync(counter, timestamp_s)
        if window is not None:
            self._judge(window)

    def on_tpdo(self, node: int, data: bytes, timestamp_s: float) -> None:
        """A position of ``node`` in the open window.

        :raises FrameError: the frame does not decode (the window cannot be coherent).
        """
        try:
            self._assembler.on_tpdo(node, co.decode_position(data), timestamp_s)
        except co.CodecError as err:
            self._assembler.mark_bad(node)
            joint = self._joint_of[node]
            raise FrameError(
                f"joint {joint} (node {node}): {err}", code="length", joint=joint, node=node
            ) from err

    def _judge(self, window: Window) -> None:
        with self._link.lock:
            if self._link.relinking:
                return  # the bus went: a window of the old one is not read as after the loss
            self._judge_window(window)

    def _judge_window(self, window: Window) -> None:
        """Record what ``window`` says, and queue it as a sample when it is a pose."""
        if window.coherent:  # samples flow again: the next delivered one ends a loss
            self._link.back()
        if not self._attribution.judge(window):
            return
        self.coherent += 1
        if self._alarms:
            return  # withheld: read() raises EncoderFaultError naming the alarm
        counts = tuple(window.counts[n] for n in self.node_ids)
        sample = Sample(
            timestamp_s=window.timestamp_s,
            angles_deg=self._scaling().to_degrees(counts),
            counts=counts,
            status=tuple(self._status(n) for n in self.node_ids),
            sync_counter=window.counter,
        )
        self._attribution.recovered.clear()
        try:
            self._samples.put_nowait(sample)
        except queue.Full:
            self._samples.get_nowait()
            self._samples.put_nowait(sample)
            self.overrun += 1

    def _status(self, node: int) -> EncoderStatus:
        status = EncoderStatus.OK
        if node in self._attribution.recovered:
            status |= EncoderStatus.RECOVERED
        if node in self._heartbeats.late:
            status |= EncoderStatus.HEARTBEAT_LATE
        return status
