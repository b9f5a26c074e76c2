"""SYNC production: the appliance's SYNC at a steady rate, counter 1..overflow, and its stop.

The interface's own cyclic sender when it has one (SocketCAN's kernel broadcast manager, some
adapters' hardware), else a paced thread (:class:`_SyncThread`) that never sends two SYNCs closer
than half a period.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import can

from armcal.drivers import canopen_codec as co
from armcal.drivers.errors import DriverError

log = logging.getLogger(__name__)

#: ``send(cob_id, data)``: puts one frame on the bus, raising ``DriverError``.
Send = Callable[[int, bytes], None]


class SyncProducer:
    """Starts and stops the SYNC of one bus.

    :param counter_overflow: SYNC counter runs 1..this; 0 sends SYNC without a counter.
    :param on_error: hears of a send of the SYNC thread that failed.
    """

    def __init__(
        self,
        rate_hz: float,
        counter_overflow: int,
        send: Send,
        on_error: Callable[[DriverError], None],
    ) -> None:
        self.period_s = 1.0 / rate_hz
        if counter_overflow:
            self._frames = [co.sync(c) for c in range(1, counter_overflow + 1)]
        else:
            self._frames = [co.sync()]
        self._send, self._on_error = send, on_error
        self._task: Any = None

    def start(self, bus: can.BusABC, interface: str) -> None:
        """SYNC on ``bus``, from counter 1."""
        if type(bus)._send_periodic_internal is not can.BusABC._send_periodic_internal:
            messages = [
                can.Message(arbitration_id=i, data=d, is_extended_id=False) for i, d in self._frames
            ]
            try:
                self._task = bus.send_periodic(messages, self.period_s)
                return
            except (can.CanError, OSError) as err:  # e.g. a kernel without can-bcm
                log.warning("no cyclic sender in %s (%s); SYNC from a thread", interface, err)
        self._task = _SyncThread(self._send, self._frames, self.period_s, self._on_error)

    def stop(self) -> None:
        """No more SYNC; safe to call when none runs."""
        if self._task is None:
            return
        try:
            self._task.stop()
        except (can.CanError, OSError) as err:  # the kernel dropped it with the interface
            log.debug("stopping SYNC: %s", err)
        thread = getattr(self._task, "thread", None)  # ours; the kernel's has none
        if thread is not None:
            thread.join()
        self._task = None

    def starved(self, timeout_s: float) -> bool:
        """Our SYNC thread sent nothing for over half of ``timeout_s`` past its period: the
        host did not run it (never true of the interface's own sender)."""
        return isinstance(self._task, _SyncThread) and self._task.starved(timeout_s)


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
