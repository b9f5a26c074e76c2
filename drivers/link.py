"""Whether the CAN bus is there: a bus that went away is one "bus lost" incident, reopened.

A socket on an interface that was deleted (a USB adapter pulled), taken down, or a bus-off
error frame: the bus is lost until samples flow again. Any thread may see it (receive, SYNC, a
caller's send); the receive thread reopens it after a backoff (``CanEncoderSource._reopen_bus``).
"""

from __future__ import annotations

import errno
import logging
import os
import threading
from collections.abc import Callable

import can

from armcal.drivers.base import LOST_PREFIX, Backoff
from armcal.drivers.errors import DriverError, LinkLostError

log = logging.getLogger(__name__)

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


class LinkKeeper:
    """The "bus lost" incident of one channel, the request to reopen it, and the backoff.

    :param record: records the incident (``EncoderSource.record_fault``).
    :param forget: drops what was queued from the bus that went (called under :attr:`lock`).
    """

    def __init__(
        self, channel: str, record: Callable[[DriverError], object], forget: Callable[[], None]
    ) -> None:
        self.channel = channel
        self._record, self._forget = record, forget
        self.backoff = Backoff(RELINK_FIRST_S, RELINK_MOST_S)
        #: Held while judging a window, and while the loss or the reopen changes the state.
        self.lock = threading.Lock()
        #: The receive thread is to close and reopen the bus (set and cleared under ``lock``).
        self.relinking = False
        #: The bus went and no coherent sample came since: the incident's error.
        self.lost: LinkLostError | None = None

    def reset(self) -> None:
        """A source opened afresh: nothing lost."""
        self.relinking, self.lost = False, None

    def as_lost(self, err: Exception) -> LinkLostError | None:
        """``err`` as a "bus lost" fault when it says the interface went or went down."""
        code = err.error_code if isinstance(err, can.CanError) else getattr(err, "errno", None)
        if code not in LOST_ERRNOS:
            return None
        lost = self.lost_error(LOST_ERRNOS[code], os.strerror(code))
        lost.__cause__ = err
        return lost

    def lost_error(self, how: str, detail: str) -> LinkLostError:
        hint = LOST_HINTS[how].format(channel=self.channel)
        return LinkLostError(f"{LOST_PREFIX}{self.channel} {how} ({detail}); {hint}")

    def lose(self, err: LinkLostError) -> None:
        """The bus went: one incident until samples flow again; the receive thread reopens."""
        with self.lock:
            self.relinking = True
            lost = self.lost
            if lost is None:
                lost = self.lost = err
                log.warning("%s; reopening", err)
            self._forget()
        self._record(lost)

    def back(self) -> None:
        """A coherent window came: the bus is back (if it was lost)."""
        if self.lost is not None:
            self.lost = None
            self.backoff.reset()
            log.info("CAN bus %s back", self.channel)
