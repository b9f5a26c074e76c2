"""The nodes' heartbeats (CiA 301 producer heartbeat): which node has gone quiet for too long."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from armcal.drivers.errors import DriverError, EncoderTimeoutError


class HeartbeatWatch:
    """Flags a node whose last heartbeat is older than ``timeout_s`` (0: never), once until it
    beats again; its samples carry ``HEARTBEAT_LATE`` meanwhile.

    :param joint_of: joint number (1-based) of each node ID watched.
    :param record: records the fault (``EncoderSource.record_fault``).
    """

    def __init__(
        self,
        joint_of: Mapping[int, int],
        timeout_s: float,
        record: Callable[[DriverError], object],
    ) -> None:
        self._joint_of, self.timeout_s, self._record = joint_of, timeout_s, record
        self._last_s: dict[int, float] = {}
        #: Nodes flagged late, until their next heartbeat.
        self.late: set[int] = set()

    def restart(self, now_s: float) -> None:
        """A fresh bus: a node that never sends a heartbeat is flagged one timeout after now."""
        self._last_s = dict.fromkeys(self._joint_of, now_s)
        self.late.clear()

    def seen(self, node: int, now_s: float) -> None:
        self._last_s[node] = now_s
        self.late.discard(node)

    def check(self, now_s: float) -> None:
        """Record a fault for every node newly late."""
        if not self.timeout_s:
            return
        for node, seen_s in self._last_s.items():
            if node not in self.late and now_s - seen_s > self.timeout_s:
                self.late.add(node)
                joint = self._joint_of[node]
                self._record(
                    EncoderTimeoutError(
                        f"joint {joint} (node {node}): no heartbeat for {self.timeout_s} s",
                        joint=joint,
                        node=node,
                    )
                )
