"""The one verdict on a calibration, computed here for every face (summary, ``--json``, the
``result`` event, the report, the record, the TUI's card).

A calibration passes when, against the maximum permissible errors (``tol_point_mm``,
``tol_length_mm``, verify's rule, ASME B89.4.22), every seat's largest deviation from its mean
tip on the poses the fit did not use (held out; the training poses when none were) is within the
point tolerance, and the predicted worst point error and worst length error (upper bounds at
95 % coverage over the test volume, armcal.calib.volumetric) are within theirs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from armcal.api.defaults import TOL_LENGTH_MM, TOL_POINT_MM
from armcal.calib.identify import Identification
from armcal.calib.profile import ArmProfile
from armcal.calib.verification import check_tolerances


@dataclass(frozen=True)
class Tolerances:
    """The maximum permissible errors a result is judged against (mm)."""

    point_mm: float = TOL_POINT_MM
    length_mm: float = TOL_LENGTH_MM

    def __post_init__(self) -> None:
        check_tolerances(self.point_mm, self.length_mm)

    @classmethod
    def of(
        cls, profile: ArmProfile, point_mm: float | None = None, length_mm: float | None = None
    ) -> Tolerances:
        """The given ones, else the profile's point tolerance, else the defaults."""
        point = point_mm if point_mm is not None else profile.tol_point_mm or TOL_POINT_MM
        return cls(point, TOL_LENGTH_MM if length_mm is None else length_mm)


@dataclass(frozen=True)
class Figure:
    """One figure judged: its key (in ``--json``), what it is, its value and tolerance (um)."""

    key: str
    name: str
    value_um: float
    tol_um: float

    @property
    def passed(self) -> bool:
        return self.value_um <= self.tol_um

    def text(self) -> str:
        """``held-out largest deviation 12.0 <= 25 um``."""
        return f"{self.name} {self.value_um:.1f} {'<=' if self.passed else '>'} {self.tol_um:g} um"


@dataclass(frozen=True)
class Verdict:
    """Pass or fail, with every figure judged (:func:`judge`)."""

    tolerances: Tolerances
    figures: tuple[Figure, ...]

    @property
    def passed(self) -> bool:
        return all(f.passed for f in self.figures)

    @property
    def word(self) -> str:
        return "PASS" if self.passed else "FAIL"

    @property
    def reason(self) -> str:
        """Why: the figures that failed, or all of them when it passed."""
        shown = self.figures if self.passed else [f for f in self.figures if not f.passed]
        return "; ".join(f.text() for f in shown)

    def line(self) -> str:
        """``PASS - held-out largest deviation 12.0 <= 25 um; ...``."""
        return f"{self.word} - {self.reason}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "passed": self.passed,
            "tol_point_mm": self.tolerances.point_mm,
            "tol_length_mm": self.tolerances.length_mm,
            "figures_um": {f.key: f.value_um for f in self.figures},
            "failed": [f.key for f in self.figures if not f.passed],
        }


def judge(result: Identification, tolerances: Tolerances) -> Verdict:
    """The verdict on ``result`` against ``tolerances`` (the module's rule)."""
    after = result.validation
    basis = "held-out" if "holdout" in result.after else "training (none held out)"
    point_um, length_um = 1000.0 * tolerances.point_mm, 1000.0 * tolerances.length_mm
    bound = f"{100 * result.accuracy.coverage:g} % bound"
    figures = [
        Figure(
            "largest_deviation_um",
            f"{basis} largest deviation",
            1000.0 * max(s.spat_max_mm for s in after.seats),
            point_um,
        ),
        Figure(
            "predicted_worst_point_um",
            f"predicted worst point ({bound})",
            result.accuracy.worst_point_um,
            point_um,
        ),
    ]
    if result.accuracy.worst_length_um is not None:
        figures.append(
            Figure(
                "predicted_worst_length_um",
                f"predicted worst length ({bound})",
                result.accuracy.worst_length_um,
                length_um,
            )
        )
    return Verdict(tolerances, tuple(figures))
