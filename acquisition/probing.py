"""The ISO 10360-12 reverification as a guided sequence: what to probe, and when a point is taken.

:func:`reverification_plan` lists the prompts in order: the surface points of the reference
sphere at each of its positions (spread over the reachable hemisphere), the points of each
named articulation for L_Dia, then each end of the length standard at each placement and
repetition. :class:`ProbeCapture` is fed one sample at a time (no I/O, no clock of its own) and
takes a point when the probe is still, by the cone capture's stillness rule
(:class:`~armcal.acquisition.stillness.StillnessDetector`: every joint within ``still_tol_deg``
peak to peak for ``hold_s``, no fault, no non-OK status, no gap over ``max_gap_s``): the
window's mean reading. Unlike the cone capture it takes exactly one point
per prompt and has no seat radius, separation or spread test (surface points are meant to be
scattered); the arm must have moved (a broken window) since the previous point before the next
one can be taken, so one still pose is never two points.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from armcal.acquisition.stillness import Hold, StillnessDetector
from armcal.base.errors import ConfigError
from armcal.drivers.base import Sample

#: armcal's named articulations for L_Dia, in the order they are prompted.
ARTICULATIONS = (
    "elbow up, wrist neutral",
    "elbow up, wrist rolled 90 deg",
    "elbow up, wrist rolled -90 deg and tilted back",
    "elbow up, wrist rolled 180 deg",
    "elbow up, wrist rolled 45 deg and tilted back",
)


@dataclass(frozen=True)
class Counts:
    """How much is probed (armcal's defaults; docs/iso10360.md says which the standard fixes)."""

    sphere_points: int = 25
    sphere_positions: int = 2
    articulation_points: int = 5
    articulations: int = 5
    length_placements: int = 7
    length_repetitions: int = 3

    def __post_init__(self) -> None:
        least = {
            "sphere_points": 5,
            "sphere_positions": 1,
            "articulation_points": 5,
            "articulations": 2,
            "length_placements": 1,
            "length_repetitions": 1,
        }
        most = {"sphere_positions": 2, "articulations": len(ARTICULATIONS), "length_placements": 7}
        for name, low in least.items():
            value = getattr(self, name)
            high = most.get(name, 1000)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ConfigError(f"{name} must be an integer in {low}..{high}, got {value!r}")


@dataclass(frozen=True)
class Prompt:
    """One point to probe: which test, where, and what to tell the operator."""

    test: str  # "size" (P_Size, P_Form), "ldia" or "length"
    group: str  # sphere position, articulation or placement
    index: int  # 1-based within the group (a length end: the repetition)
    text: str
    instruction: dict = field(default_factory=dict)
    end: str = ""  # "a" or "b" for a length end


def hemisphere_directions(n: int, *, low_deg: float = 10.0) -> np.ndarray:
    """``n`` unit vectors spread over the upper hemisphere from ``low_deg`` elevation to the
    pole (a Fibonacci spiral: even in area, no two alike)."""
    k = np.arange(n) + 0.5
    sin_el = np.sin(np.radians(low_deg)) + (1.0 - np.sin(np.radians(low_deg))) * k / n
    az = np.pi * (1.0 + 5**0.5) * k
    cos_el = np.sqrt(1.0 - sin_el**2)
    return np.column_stack([cos_el * np.cos(az), cos_el * np.sin(az), sin_el])


def _where(direction: np.ndarray) -> str:
    az = np.degrees(np.arctan2(direction[1], direction[0])) % 360.0
    el = np.degrees(np.arcsin(np.clip(direction[2], -1.0, 1.0)))
    return f"azimuth {az:.0f} deg, elevation {el:.0f} deg"


def reverification_plan(
    counts: Counts, sphere_positions: tuple[str, ...] = ("1", "2"), ldia_position: str = "ldia"
) -> tuple[Prompt, ...]:
    """Every prompt of the reverification, in order."""
    prompts = []
    directions = hemisphere_directions(counts.sphere_points)
    for position in sphere_positions[: counts.sphere_positions]:
        for i, d in enumerate(directions, 1):
            text = (
                f"sphere at position {position}, point {i} of {counts.sphere_points}: touch it "
                f"at {_where(d)}"
            )
            instruction = {"op": "probe", "sphere": position, "direction": d.tolist()}
            prompts.append(Prompt("size", position, i, text, instruction))
    art_directions = hemisphere_directions(counts.articulation_points, low_deg=20.0)
    for a, name in enumerate(ARTICULATIONS[: counts.articulations], 1):
        for i, d in enumerate(art_directions, 1):
            text = (
                f"L_Dia articulation {a} ({name}), point {i} of {counts.articulation_points}: "
                f"touch the sphere at {_where(d)}"
            )
            instruction = {
                "op": "probe",
                "sphere": ldia_position,
                "direction": d.tolist(),
                "articulation": a,
            }
            prompts.append(Prompt("ldia", str(a), i, text, instruction))
    for p in range(1, counts.length_placements + 1):
        for r in range(1, counts.length_repetitions + 1):
            for end in ("a", "b"):
                text = (
                    f"length standard placement {p}, repetition {r}: seat the probe in end "
                    f"{end.upper()}"
                )
                instruction = {"op": "seat", "placement": str(p), "end": end}
                prompts.append(Prompt("length", str(p), r, text, instruction, end))
    return tuple(prompts)


@dataclass(frozen=True)
class ProbeSettings:
    """The stillness rule (the cone capture's defaults)."""

    still_tol_deg: float = 0.002
    hold_s: float = 0.25
    max_gap_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("still_tol_deg", "hold_s", "max_gap_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0 < value < 30):
                raise ConfigError(f"{name} must be a positive number below 30, got {value!r}")


@dataclass(frozen=True)
class ProbedPoint:
    """A point taken: its prompt, the window's mean reading (deg) and when."""

    prompt: Prompt
    readings_deg: np.ndarray
    timestamp_s: float
    samples: int


class ProbeCapture:
    """Takes one still point per prompt, in order; :attr:`prompt` is the one waited for."""

    def __init__(self, plan: tuple[Prompt, ...], settings: ProbeSettings = ProbeSettings()):
        if not plan:
            raise ConfigError("a reverification with nothing to probe")
        self.plan = plan
        self.settings = settings
        self.points: list[ProbedPoint] = []
        self._stillness = StillnessDetector(
            still_tol_deg=settings.still_tol_deg,
            hold_s=settings.hold_s,
            max_gap_s=settings.max_gap_s,
        )
        self._armed = False  # the arm has moved since the last point

    @property
    def done(self) -> bool:
        return len(self.points) == len(self.plan)

    @property
    def prompt(self) -> Prompt | None:
        return None if self.done else self.plan[len(self.points)]

    def feed(self, sample: Sample) -> ProbedPoint | None:
        """The point taken with this sample, if one is."""
        if self.done:
            return None
        had_window = self._stillness.window is not None
        hold = self._stillness.feed(sample)
        if hold is Hold.BROKEN:
            self._armed = self._armed or had_window
            return None
        if not self._armed or hold is Hold.STILL:
            return None
        assert self.prompt is not None
        window = self._stillness.take()
        point = ProbedPoint(self.prompt, window.mean_deg, window.last_s, window.samples)
        self.points.append(point)
        self._armed = False
        return point
