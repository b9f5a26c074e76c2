"""The job's events as JSON-ready dicts: one stream for ``--events json``, the human text and
the Python API's callback alike (format in ``docs/events.md``).

Every event is a dict with ``"event"`` (its kind) and ``"t_s"`` (seconds since the job began);
the first is ``start``, carrying :data:`FORMAT` and :data:`FORMAT_VERSION`. A
:class:`CaptureEvents` turns the acquisition runner's callbacks into events: ``state`` on every
change of the capture state, one event per capture event, and a ``progress`` tick at most every
:data:`TICK_S`.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TextIO

from armcal.acquisition.capture import Progress
from armcal.acquisition.capture_events import CaptureEvent, EventKind
from armcal.base.jsonvalues import finite

FORMAT = "armcal-events"
FORMAT_VERSION = 1
#: Least seconds between two ``progress`` ticks.
TICK_S = 1.0

Event = dict[str, Any]
EventCallback = Callable[[Event], None]

#: Capture event kinds that are rejections, and the reason each gives.
REJECTIONS = {
    EventKind.DUPLICATE: "duplicate",
    EventKind.OUTLIER: "outlier",
    EventKind.OFF_SEAT: "off_seat",
    EventKind.SEAT_FULL: "seat_full",
}


class Emitter:
    """Stamps events with ``t_s`` and hands them to ``callback`` (nothing when it is None)."""

    def __init__(self, callback: EventCallback | None, command: str) -> None:
        self._callback = callback
        self._start_s = time.monotonic()
        self.emit("start", format=FORMAT, format_version=FORMAT_VERSION, command=command)

    def emit(self, name: str, /, **fields: Any) -> None:
        if self._callback is not None:
            t_s = round(time.monotonic() - self._start_s, 3)
            self._callback({"event": name, "t_s": t_s, **fields})

    def stage_printer(self) -> Callable[[str, int, float], None]:
        """An identification progress callback: a ``stage`` event on each new stage and every
        500 iterations."""
        last: dict[str, str | None] = {"stage": None}

        def show(stage: str, iteration: int, best_f: float) -> None:
            if stage != last["stage"] or iteration % 500 == 0:
                self.emit("stage", stage=stage, iteration=iteration, best_f_mm=best_f)
                last["stage"] = stage

        return show


def _capture_fields(event: CaptureEvent) -> dict[str, Any]:
    fields: dict[str, Any] = {"seat": event.seat, "message": event.message}
    fields["timestamp_s"] = event.timestamp_s
    if event.pose is not None:
        fields["readings_deg"] = list(event.pose.readings_deg)
    if event.undone is not None:
        fields["readings_deg"] = list(event.undone.readings_deg)
    if event.instruction is not None:
        fields["instruction"] = dict(event.instruction)
    if event.rejection is not None:
        fields |= {
            "readings_deg": list(event.rejection.readings_deg),
            "distance_deg": event.rejection.distance_deg,
            "nearest": event.rejection.nearest,
            "detail": event.rejection.reason,
        }
    if event.figures is not None:
        fields |= dict(event.figures)
    if event.fault is not None:
        fault = dataclasses.asdict(event.fault)
        fields |= {"fault_" + k if k == "message" else k: v for k, v in fault.items()}
    return fields


class CaptureEvents:
    """The acquisition runner's ``progress`` callback, as events."""

    def __init__(self, emitter: Emitter) -> None:
        self._emitter = emitter
        self._state: str | None = None
        self._next_tick_s = 0.0

    def __call__(self, progress: Progress, events: Sequence[CaptureEvent]) -> None:
        for event in events:
            kind = event.kind
            fields = _capture_fields(event)
            if kind in REJECTIONS:
                self._emitter.emit("rejected", reason=REJECTIONS[kind], **fields)
            elif kind is EventKind.CAPTURED:
                self._emitter.emit("captured", count=progress.counts[event.seat or ""], **fields)
            else:
                self._emitter.emit(kind.value, **fields)
        if progress.state.value != self._state:
            self._state = progress.state.value
            self._emitter.emit("state", state=self._state, seat=progress.seat)
        now_s = time.monotonic()
        if now_s >= self._next_tick_s:
            self._next_tick_s = now_s + TICK_S
            self._emitter.emit("progress", **_progress_fields(progress))


def _progress_fields(progress: Progress) -> dict[str, Any]:
    return {
        "state": progress.state.value,
        "seat": progress.seat,
        "counts": dict(progress.counts),
        "poses_per_seat": progress.poses_per_seat,
        "duplicates": progress.duplicates,
        "faults": progress.faults,
        "live_error_mm": progress.live_error_mm,
        "seat_f_mm": progress.seat_f_mm,
    }


def json_lines(stream: TextIO = sys.stdout) -> EventCallback:
    """Writes each event as one JSON line, flushed (a script reads them as they come)."""

    def write(event: Mapping[str, Any]) -> None:
        stream.write(json.dumps(finite(event), allow_nan=False, default=str) + "\n")
        stream.flush()

    return write


def human_text(stream: TextIO = sys.stderr) -> EventCallback:
    """The same events as the operator's text: messages and identification stages."""

    def write(event: Mapping[str, Any]) -> None:
        kind, t_s = event["event"], event["t_s"]
        if "message" in event and kind != "result":
            print(f"[{t_s:7.1f} s] {event['message']}", file=stream)
        elif kind == "stage":
            print(
                f"  {event['stage']:>13} iteration {event['iteration']:5d}  "
                f"F = {event['best_f_mm']:.5f} mm",
                file=stream,
            )

    return write
