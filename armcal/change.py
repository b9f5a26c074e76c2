"""Has the arm changed since a previous calibration? The rule, stated once.

A parameter identified in both records has **moved** when

    |new - old| > MOVE_SIGMAS * sqrt(sd_old^2 + sd_new^2)

(3 combined standard deviations: two calibrations of an unchanged arm differ by that much for
one parameter in 27 only about once in 14 comparisons if the deviations were independent; they
are in fact correlated, which makes it rarer). Parameters held in either record are not judged,
and none is when only one of the two calibrations had a length reference: the other held the
scale (a parameter fixed at nominal), so every length differs by that scale, not by a change.
Independently, the previous parameters are scored on the new poses: F of the old parameters
above ``F_RATIO`` times the new fit's F (the floor those poses allow) means the old parameters
no longer describe the arm, even when no single parameter moved clearly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from armcal.base.errors import ConfigError
from armcal.calib.objective import objective
from armcal.calib.parameters import NAMES, UNITS
from armcal.records import Record, same_encoders

MOVE_SIGMAS = 3.0
F_RATIO = 2.0
#: Moved parameters named in the message (the most significant first); the report has all.
SHOWN = 3


@dataclass(frozen=True)
class Moved:
    """One parameter that moved beyond its uncertainty."""

    name: str
    change: float
    limit: float
    unit: str


@dataclass(frozen=True)
class Comparison:
    """``new`` against ``old``: every parameter's change, those that moved, F across."""

    old: Record
    new: Record
    changes: dict[str, float]
    #: Each change's limit (None where a record holds the parameter).
    limits: dict[str, float | None]
    moved: list[Moved]
    #: F of the old parameters on the new poses, and of the new ones (None: no poses kept).
    f_previous_on_new_mm: float | None
    floor_mm: float | None
    #: Why the parameters were not judged (one held the scale, one identified it), else None.
    not_judged: str | None = None
    #: That the two calibrations' accuracy figures were predicted by different methods, else None.
    predicted_differently: str | None = None

    @property
    def changed(self) -> bool:
        return bool(self.moved) or self.f_far_above_floor

    @property
    def f_far_above_floor(self) -> bool:
        if self.f_previous_on_new_mm is None or self.floor_mm is None:
            return False
        return self.f_previous_on_new_mm > F_RATIO * self.floor_mm

    @property
    def since(self) -> str:
        return self.old.recorded_utc[:10]

    def message(self) -> str:
        """``arm has changed since 2026-11-02: a3 +0.21 mm`` (or that it has not)."""
        if self.not_judged is not None and not self.changed:
            return f"no change found on these poses since {self.since}; {self.not_judged}"
        if not self.changed:
            return f"no change beyond the uncertainties since {self.since}"
        parts = [f"{m.name} {m.change:+.3g} {m.unit}" for m in self.moved[:SHOWN]]
        if len(self.moved) > SHOWN:
            parts[-1] += f" and {len(self.moved) - SHOWN} more parameters"
        if self.f_far_above_floor:
            assert self.f_previous_on_new_mm is not None and self.floor_mm is not None
            ratio = (
                f"{self.f_previous_on_new_mm / self.floor_mm:.1f} x"
                if self.floor_mm > 0
                else "above"
            )
            parts.append(
                f"F of the previous parameters on these poses {self.f_previous_on_new_mm:.4f} mm, "
                f"{ratio} the new {self.floor_mm:.4f} mm"
            )
        if self.not_judged is not None:
            parts.append(self.not_judged)
        return f"arm has changed since {self.since}: " + "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        return {
            "changed": self.changed,
            "since_utc": self.old.recorded_utc,
            "previous_record": self.old.id if self.old.id is not None else -1,
            "moved": [m.__dict__ for m in self.moved],
            "f_previous_on_new_mm": self.f_previous_on_new_mm,
            "floor_mm": self.floor_mm,
            "parameters_not_judged": self.not_judged,
            "predicted_differently": self.predicted_differently,
            "message": self.message(),
        }


def check_comparable(a: Record, b: Record) -> None:
    """Two records compare when they are of one kind and of one arm (same profile name, no
    serial number that disagrees).

    :raises ConfigError: saying which differs.
    """
    if a.kind != b.kind:
        raise ConfigError(
            f"record {a.id} is a {a.kind}, record {b.id} a {b.kind}: compare two calibrations "
            "or two verifications"
        )
    if a.arm != b.arm or not same_encoders(a.encoder_serials, b.encoder_serials):
        raise ConfigError(
            f"record {a.id} is of {a.identity()}, record {b.id} of {b.identity()}: "
            "another arm, nothing to compare"
        )


def compare(old: Record, new: Record) -> Comparison:
    """Judge ``new`` against ``old`` by the rule in the module docstring."""
    delta = np.asarray(new.parameters) - np.asarray(old.parameters)
    changes: dict[str, float] = {}
    limits: dict[str, float | None] = {}
    moved: list[Moved] = []
    not_judged = _scales_differ(old, new)
    for i, name in enumerate(NAMES):
        changes[name] = float(delta[i])
        sd_old, sd_new = old.std.get(name), new.std.get(name)
        held = name in old.held or name in new.held
        if sd_old is None or sd_new is None or held or not_judged is not None:
            limits[name] = None
            continue
        limit = MOVE_SIGMAS * float(np.hypot(sd_old, sd_new))
        limits[name] = limit
        if abs(delta[i]) > limit:
            moved.append(Moved(name, float(delta[i]), limit, UNITS[i]))
    moved.sort(key=lambda m: -abs(m.change) / m.limit)
    f_old = floor = None
    if new.poses is not None:
        f_old = float(objective(old.parameters, new.poses)[0])
        floor = float(objective(new.parameters, new.poses)[0])
    predicted = _predicted_differently(old, new)
    return Comparison(old, new, changes, limits, moved, f_old, floor, not_judged, predicted)


def prediction_method(record: Record) -> int | None:
    """The accuracy prediction method of a calibration (1 before records carried it)."""
    if record.kind != "calibration":
        return None
    return int(record.figures.get("prediction_method", 1))


def _predicted_differently(old: Record, new: Record) -> str | None:
    a, b = prediction_method(old), prediction_method(new)
    if a == b:
        return None
    return (
        f"predicted accuracy figures not comparable: record {old.id} was predicted by method "
        f"{a}, record {new.id} by method {b} (method 1 gave 2 sigma of the noise alone at "
        "points within 0.65 of the reach, and per-point F figures that were medians, not "
        "bounds; method 2 gives upper bounds at 95 % coverage over the whole reach)"
    )


def _scale_held(record: Record) -> bool:
    """A calibration without a length reference: its scale is held, not identified."""
    return record.kind == "calibration" and not record.figures.get("length_errors_mm")


def _scales_differ(old: Record, new: Record) -> str | None:
    """Why the parameters of ``old`` and ``new`` cannot be judged against each other, if so."""
    if _scale_held(old) == _scale_held(new):
        return None
    held, measured = ("the previous", "this") if _scale_held(old) else ("this", "the previous")
    return (
        f"parameters not compared: {held} calibration held the scale (no length reference), "
        f"{measured} one identified it with a bar, so its lengths differ by the scale, not by a "
        "change of the arm"
    )
