"""The one python-can bus a CAN source talks through, shared by its receive thread, its SYNC and
its callers: one send at a time, and a send that finds the interface gone starts the "bus lost"
incident (:class:`armcal.drivers.link.LinkKeeper`)."""

from __future__ import annotations

import logging
import socket
import threading

import can

from armcal.drivers.base import LOST_PREFIX
from armcal.drivers.errors import BusError, LinkLostError
from armcal.drivers.link import LinkKeeper

log = logging.getLogger(__name__)


class CanPort:
    """The open bus of one source (None while closed, or lost until reopened)."""

    def __init__(self, interface: str, channel: str, link: LinkKeeper) -> None:
        self.interface, self.channel, self._link = interface, channel, link
        self.bus: can.BusABC | None = None
        self._lock = threading.Lock()

    def exists(self) -> bool:
        """False when a SocketCAN interface is known to be absent (no attempt, no log line
        from python-can); True for other interfaces, whose opening will tell."""
        if self.interface != "socketcan":
            return True
        try:
            socket.if_nametoindex(str(self.channel))
        except OSError:
            return False
        return True

    def attach(self, bus: can.BusABC) -> None:
        """Send on ``bus`` from now on (it was just opened)."""
        with self._lock:
            self.bus = bus

    def close(self) -> None:
        """Shut the bus down, if open: a send meanwhile finds it closed."""
        with self._lock:
            if self.bus is None:
                return
            bus, self.bus = self.bus, None
            try:
                bus.shutdown()
            except (can.CanError, OSError) as err:
                log.debug("closing the CAN bus: %s", err)

    def send(self, cob_id: int, data: bytes) -> None:
        """One frame on the bus.

        :raises LinkLostError: the bus is closed, or the interface went (the incident starts).
        :raises BusError: the send failed otherwise.
        """
        message = can.Message(arbitration_id=cob_id, data=data, is_extended_id=False)
        try:
            with self._lock:
                bus = self.bus
                if bus is None:
                    raise self._link.lost or LinkLostError(f"{LOST_PREFIX}{self.channel} closed")
                bus.send(message, timeout=0.1)
        except (can.CanError, OSError) as err:
            lost = self._link.as_lost(err)
            if lost is None:
                raise BusError(f"sending 0x{cob_id:03X} failed: {err}") from err
            self._link.lose(lost)
            raise lost from err
