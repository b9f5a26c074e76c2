"""What the capture says and records: its events, and the poses and refusals they carry.

Apart from the machine (:mod:`armcal.acquisition.capture`) so that its collaborators build them
too: the judging of a still window (:mod:`armcal.acquisition.judging`) words its own events.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass

from armcal.drivers.base import FaultEvent


class EventKind(enum.Enum):
    PROMPT = "prompt"
    HOLD_STILL = "hold_still"
    CAPTURED = "captured"
    DUPLICATE = "duplicate"
    OUTLIER = "outlier"
    OFF_SEAT = "off_seat"
    SEAT_FULL = "seat_full"
    SEAT_CHANGED = "seat_changed"
    UNDONE = "undone"
    FAULT = "fault"
    #: The predicted accuracy of the poses so far (a guided capture,
    #: ``armcal.acquisition.guidance``).
    PREDICTION = "prediction"
    #: No pose for :data:`~armcal.acquisition.stall.STALL_S`: what stood in the way, and what
    #: to do.
    STALLED = "stalled"
    DONE = "done"


@dataclass(frozen=True)
class Stillness:
    """How still a captured window was."""

    window_s: float
    samples: int
    #: Peak-to-peak of each joint's readings over the window (deg).
    span_deg: tuple[float, ...]
    #: Longest serial poll in the window (s); None for CAN samples.
    max_poll_s: float | None


@dataclass(frozen=True)
class CapturedPose:
    """One pose: the window's mean readings (deg) in a seat, at the window's last sample."""

    seat: str
    timestamp_s: float
    readings_deg: tuple[float, ...]
    stillness: Stillness


@dataclass(frozen=True)
class Rejection:
    """A still pose refused: ``kind`` "duplicate" of pose ``nearest`` (an index into the poses),
    ``distance_deg`` away, or "outlier" (its tip outside the seat's spread; ``reason`` says)."""

    seat: str
    timestamp_s: float
    readings_deg: tuple[float, ...]
    distance_deg: float | None
    nearest: int | None
    kind: str = "duplicate"
    reason: str = ""


@dataclass(frozen=True)
class CaptureEvent:
    """Something the operator should see; ``pose``/``rejection``/``undone`` (a pose taken back)
    ride along for the journal, ``fault`` for a headless client (``armcal --events json``)."""

    kind: EventKind
    message: str
    timestamp_s: float
    seat: str | None = None
    pose: CapturedPose | None = None
    rejection: Rejection | None = None
    undone: CapturedPose | None = None
    #: What the operator is asked to do, for an operator that reads it (the simulated one):
    #: ``{"op": "seat", "seat": "B"}``, ``{"op": "swing", "joint": 4, "range_deg": 180}``.
    instruction: Mapping[str, object] | None = None
    fault: FaultEvent | None = None
    #: The figures the message states, by name (a prediction's: ``worst_point_um``, ...).
    figures: Mapping[str, object] | None = None
