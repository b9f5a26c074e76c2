"""How long a capture has gone without a pose, what stood in the way, and the samples' pace.

No pose for :data:`STALL_S` (the samples' clock) while the arm should be giving poses is said,
with the hindrances seen since the latest pose, and again after as long. Samples that come
farther apart than ``max_gap_s`` can never make a still window: that is said once, as soon as
:data:`RATE_SAMPLES` gaps tell the rate.
"""

from __future__ import annotations

import collections
from typing import TYPE_CHECKING

import numpy as np

from armcal.acquisition import prompts
from armcal.acquisition.capture_events import CaptureEvent, EventKind

if TYPE_CHECKING:  # the capture's settings and book: what the notices name
    from armcal.acquisition.capture import CaptureSettings
    from armcal.acquisition.seatbook import SeatBook

#: No pose captured for this long (s) while the arm should be giving poses is a stall.
STALL_S = 60.0
#: Gaps between samples seen before their rate is compared with ``max_gap_s``.
RATE_SAMPLES = 20
#: The latest gaps the samples' rate is taken over.
GAPS_KEPT = 50


class StallWatch:
    """The time since the latest pose (or the start) and what was seen instead."""

    def __init__(self) -> None:
        #: When the wait for a pose began (None: none is awaited, the operator has the word).
        self.since_s: float | None = None
        self.hindrances: collections.Counter[str] = collections.Counter()
        self._gaps_s: collections.deque[float] = collections.deque(maxlen=GAPS_KEPT)
        self._rate_judged = False

    def gap(self, gap_s: float) -> None:
        """One more gap between consecutive samples."""
        self._gaps_s.append(gap_s)

    def median_gap_s(self) -> float | None:
        """The samples' typical gap (None: no gap seen yet)."""
        return float(np.median(self._gaps_s)) if self._gaps_s else None

    def rate_known(self) -> bool:
        """True once only: as soon as enough gaps are seen to judge the samples' rate."""
        if self._rate_judged or len(self._gaps_s) < RATE_SAMPLES:
            return False
        self._rate_judged = True
        return True

    def hinder(self, kind: str) -> None:
        """A pose refused, or a fault: ``kind`` stood in the way of a pose."""
        self.hindrances[kind] += 1

    def wait(self, t: float) -> None:
        """Poses are awaited from ``t`` unless they already were."""
        if self.since_s is None:
            self.since_s = t

    def pause(self) -> None:
        """Waiting for the operator's word is not a stall."""
        self.since_s = None

    def progressed(self, t: float) -> None:
        """A pose at ``t``: the wait and its hindrances start anew."""
        self.since_s, self.hindrances = t, collections.Counter()

    def stalled(self, t: float) -> tuple[float, collections.Counter[str]] | None:
        """(how long, what was seen) once no pose has come for :data:`STALL_S`; the watch then
        starts anew, so the next is said after as long again."""
        assert self.since_s is not None, "stalled() follows wait()"
        waited_s = t - self.since_s
        if waited_s < STALL_S:
            return None
        seen = self.hindrances
        self.progressed(t)
        return waited_s, seen

    def notices(
        self, t: float, settings: CaptureSettings, seat: str, book: SeatBook, *, moving_away: bool
    ) -> list[CaptureEvent]:
        """The STALLED events due at ``t`` while poses are awaited in ``seat``: once, as soon as
        the samples' rate is known, a ``max_gap_s`` they cannot meet; then no pose for a while,
        saying what was seen."""
        events = []
        if self.rate_known():
            gap_s = self.median_gap_s()
            if gap_s is not None and gap_s > settings.max_gap_s:
                text = prompts.no_still_window(settings, gap_s)
                events.append(CaptureEvent(EventKind.STALLED, text, t, seat))
        stall = self.stalled(t)
        if stall is not None:
            waited_s, seen = stall
            text = prompts.stalled(
                settings,
                seat,
                waited_s,
                seen,
                moving_away=moving_away,
                pending=book.pending(),
                median_gap_s=self.median_gap_s(),
            )
            events.append(CaptureEvent(EventKind.STALLED, text, t, seat))
        return events
