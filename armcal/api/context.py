"""What ties one job to the face that runs it, passed as one argument through every workflow."""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from armcal.events import Emitter

if TYPE_CHECKING:
    from armcal.acquisition.runner import AcquisitionRunner, ProgressCallback
    from armcal.api.identification import Stage


def _silent() -> Emitter:
    return Emitter(None, "armcal")


@dataclass(frozen=True)
class JobContext:
    """Where a job's events go, what cancels it, and who follows it.

    ``emitter``: its events (``docs/events.md``; default: none). ``cancel``: set, the job ends
    with :class:`armcal.api.Cancelled` at its next step (a capture keeps its journal).
    ``listeners``: the capture's progress, ``(snapshot, capture events)`` on the runner's
    thread. ``stages``: the identification's progress, ``(stage, iteration, best_f_mm)``.
    ``controls``: called with the capture's runner before it starts, for a face to attach the
    operator's seat confirmations and stop key.
    """

    emitter: Emitter = field(default_factory=_silent)
    cancel: threading.Event | None = None
    listeners: Sequence[ProgressCallback] = ()
    stages: Callable[[Stage, int, float], None] | None = None
    controls: Callable[[AcquisitionRunner], None] | None = None

    def cancelled(self) -> bool:
        """The face asked the job to end."""
        return self.cancel is not None and self.cancel.is_set()
