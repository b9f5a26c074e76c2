"""Judging a still window: the seat its pose is in, and whether the pose is captured or why not.

The window's mean reading is refused when its nominal tip lies in no seat the probe may be in
(off seat), in a seat that takes no more poses (seat full), when it repeats a pose of its seat
(duplicate, :mod:`armcal.acquisition.seatbook`) or when its tip lies far outside the seat's spread
(outlier, :mod:`armcal.acquisition.tip_spread`); else it is to be captured. The events saying so
are built here; the capture machine applies the judgement to its state and files the pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from armcal.acquisition import prompts
from armcal.acquisition.capture_events import (
    CapturedPose,
    CaptureEvent,
    EventKind,
    Rejection,
    Stillness,
)
from armcal.acquisition.seatbook import OffSeat, SeatBook
from armcal.acquisition.stillness import StillWindow
from armcal.acquisition.tip_spread import SpreadCheck

if TYPE_CHECKING:  # the capture's settings: the judge refuses by their rules
    from armcal.acquisition.capture import CaptureSettings


@dataclass(frozen=True)
class Judgement:
    """A still window judged: the capture's ``seat`` from now on (another one when the pose's
    tip was recognised in it), the ``probe_seat`` its tip lies in (None: off seat), the events
    saying so, and either what ``refused`` the pose (as the stall watch counts it: "off_seat",
    "seat_full", "duplicate", "outlier") or the ``pose`` to capture."""

    seat: str
    probe_seat: str | None
    events: list[CaptureEvent]
    refused: str | None = None
    pose: CapturedPose | None = None


class WindowJudge:
    """Judges still windows by the seats' book and each seat's tip-spread check.

    :param settings: the capture rules (``min_separation_deg``, for the duplicate's words).
    :param book: the poses captured so far, the machine's own book.
    """

    def __init__(self, settings: CaptureSettings, book: SeatBook) -> None:
        self.settings = settings
        self._book = book
        self._spread = SpreadCheck(settings.seats)

    def judge(
        self, window: StillWindow, current: str, params: np.ndarray, *, calibrated: bool
    ) -> Judgement:
        """The window's pose while the probe should be in seat ``current``; the tip-spread check
        judges by ``params`` (``calibrated``: a calibration's, not the nominal ones)."""
        t, reading = window.last_s, window.mean_deg
        seat = self._book.seat_of(reading, current)
        if isinstance(seat, OffSeat):
            said = CaptureEvent(EventKind.OFF_SEAT, prompts.off_seat(current, seat), t, current)
            return Judgement(current, None, [said], "off_seat")
        if self._book.full(seat):
            text = prompts.seat_full(seat, self._book.pending())
            said = CaptureEvent(EventKind.SEAT_FULL, text, t, current)
            return Judgement(current, seat, [said], "seat_full")
        events: list[CaptureEvent] = []
        if seat != current:
            text = prompts.seat_recognised(seat)
            events.append(CaptureEvent(EventKind.SEAT_CHANGED, text, t, seat))
        return self._screen(window, seat, events, params, calibrated)

    def _screen(
        self,
        window: StillWindow,
        seat: str,
        events: list[CaptureEvent],
        params: np.ndarray,
        calibrated: bool,
    ) -> Judgement:
        """A still pose in ``seat``: refused as a duplicate or an outlier, else captured."""
        t, reading = window.last_s, window.mean_deg
        readings = tuple(float(v) for v in reading)
        duplicate = self._book.duplicate_of(seat, reading)
        if duplicate is not None:
            index, distance = duplicate
            rejection = Rejection(seat, t, readings, distance, index)
            text = prompts.duplicate(index, distance, self.settings.min_separation_deg)
            events.append(CaptureEvent(EventKind.DUPLICATE, text, t, seat, rejection=rejection))
            return Judgement(seat, seat, events, "duplicate")
        outlying = self._spread.judge(
            seat, params, self._book.readings(seat), reading, calibrated=calibrated
        )
        if outlying is not None and not outlying.check_off:
            rejection = Rejection(seat, t, readings, None, None, "outlier", outlying.why)
            text = prompts.outlier(outlying.why)
            events.append(CaptureEvent(EventKind.OUTLIER, text, t, seat, rejection=rejection))
            events.append(CaptureEvent(EventKind.PROMPT, prompts.reseat(seat), t, seat))
            return Judgement(seat, seat, events, "outlier")
        if outlying is not None:
            text = prompts.spread_check_off(seat, outlying.rejected, outlying.why)
            events.append(CaptureEvent(EventKind.PROMPT, text, t, seat))
        stillness = Stillness(window.duration_s, window.samples, window.span_deg, window.max_poll_s)
        return Judgement(seat, seat, events, pose=CapturedPose(seat, t, readings, stillness))
