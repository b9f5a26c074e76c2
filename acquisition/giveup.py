"""When to give up on a failing encoder source and reopen it: one rule for every reader."""

from __future__ import annotations

import time

from armcal.drivers.errors import DriverError, DriverStateError, LinkLostError


class GiveUpRule:
    """Decides, read by read, whether a failing source should be closed and reopened.

    Reopen when the error is marked ``permanent`` (retrying cannot clear it), when the source
    is closed under us, or when reads have failed for ``reopen_after_s`` seconds in a row. A
    good read resets the rule. A lost bus or port (:class:`LinkLostError`) is never given up
    on: the source reopens it itself, and closing it would only add "cannot open" incidents.
    """

    def __init__(self, reopen_after_s: float = 3.0) -> None:
        self.reopen_after_s = reopen_after_s
        self._failing_since_s: float | None = None

    def failed(self, err: DriverError, now_s: float | None = None) -> bool:
        """Record a failed read; True when the source should be closed and reopened."""
        if isinstance(err, LinkLostError) and not err.permanent:
            return False
        now_s = time.monotonic() if now_s is None else now_s
        if self._failing_since_s is None:
            self._failing_since_s = now_s
        stuck = err.permanent or isinstance(err, DriverStateError)
        return stuck or now_s - self._failing_since_s >= self.reopen_after_s

    def reset(self) -> None:
        """A good read, or a fresh source: start counting again."""
        self._failing_since_s = None
