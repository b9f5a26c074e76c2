"""Network management (CiA 301 NMT): the nodes started at open and after a reopen, and started
again when one reboots or leaves operational, so that every node answers SYNC."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from armcal.drivers import canopen_codec as co
from armcal.drivers.alarms import AlarmBook
from armcal.drivers.errors import DriverError, EncoderFaultError


class NmtMaster:
    """Sends NMT start when the source is to start the nodes (``enabled``); else nothing.

    :param joint_of: the joint (1..6) of each node ID, in joint order.
    :param alarms: a node that reboots has no errors any more.
    :param record: records the reboot (``EncoderSource.record_fault``).
    """

    def __init__(
        self,
        joint_of: Mapping[int, int],
        send: Callable[[int, bytes], None],
        alarms: AlarmBook,
        record: Callable[[DriverError, float], object],
        *,
        enabled: bool,
    ) -> None:
        self._joint_of, self.enabled = joint_of, enabled
        self._send, self._alarms, self._record = send, alarms, record

    def start_all(self) -> None:
        """Every node to operational (at open, and after a reopen)."""
        if self.enabled:
            for node in self._joint_of:
                self._send(*co.nmt(co.NMT_START, node))

    def on_heartbeat(self, node: int, data: bytes, timestamp_s: float) -> None:
        """A heartbeat of ``node``: started again unless operational (a reboot is a fault)."""
        state = co.decode_heartbeat(data)
        if state == co.STATE_OPERATIONAL or not self.enabled:
            return
        joint = self._joint_of[node]
        if state == co.STATE_BOOTUP:
            self._alarms.clear(node)  # a reboot clears the node's errors
            self._record(
                EncoderFaultError(
                    f"joint {joint} (node {node}) rebooted; starting it again",
                    joint=joint,
                    node=node,
                ),
                timestamp_s,
            )
        self._send(*co.nmt(co.NMT_START, node))
