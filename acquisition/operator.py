"""Prompts to an operator who reads instructions: a listener on the acquisition runner's events.

Every event that carries an ``instruction`` (a seat to go to, a joint to swing further) is handed
to ``tell`` in order, on a thread of its own: the reading loop never waits for the operator. The
simulated operator is one such (``armcal.sim_fixtures.motion.MultiSeatMotion.instruct``, or the
simulated device's ``tell_operator``); a person reads the prompt's message instead, and then
there is no listener at all.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Mapping, Sequence

from armcal.acquisition.capture import Progress
from armcal.acquisition.capture_events import CaptureEvent

Instruction = Mapping[str, object]


class InstructionListener:
    """A runner ``progress`` listener delivering the events' instructions to ``tell``."""

    def __init__(self, tell: Callable[[Instruction], None]) -> None:
        self._tell = tell
        self._queue: queue.SimpleQueue[Instruction | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="armcal-operator", daemon=True)
        self._thread.start()
        #: Instructions handed to the operator so far.
        self.delivered = 0

    def __call__(self, progress: Progress, events: Sequence[CaptureEvent]) -> None:
        for event in events:
            if event.instruction is not None:
                self._queue.put(event.instruction)

    def close(self) -> None:
        """Deliver what is queued, then stop the thread."""
        self._queue.put(None)
        self._thread.join()

    def _run(self) -> None:
        while (instruction := self._queue.get()) is not None:
            self._tell(instruction)
            self.delivered += 1
