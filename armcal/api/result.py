"""A calibration's result: the identification with its validation, judged, and its figures.

Every face reads this one value: the parameter file (:meth:`CalibrationResult.parameter_file`),
the record (:func:`armcal.api.finish.record_from`), the ``result`` event
(:meth:`CalibrationResult.event_figures`), the report and the TUI's card (its
``identification`` and ``verdict``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from armcal.api.verdict import Tolerances, Verdict, judge
from armcal.calib.identify import Identification
from armcal.calib.paramfile import ParameterFile
from armcal.calib.residuals import LengthReference

#: The predicted accuracy's headline figures, by name, in the record and the ``result`` event.
_HEADLINE = ("worst_point_um", "median_point_um", "worst_length_um", "median_length_um")


@dataclass(frozen=True)
class CalibrationResult:
    """An identification and the verdict on it (:func:`armcal.api.verdict.judge`)."""

    identification: Identification
    verdict: Verdict

    @classmethod
    def judged(cls, identification: Identification, tolerances: Tolerances) -> CalibrationResult:
        """``identification`` judged against ``tolerances``."""
        return cls(identification, judge(identification, tolerances))

    def parameter_file(self, arm_name: str, lengths: tuple[LengthReference, ...]) -> ParameterFile:
        """The controller's parameter file (``docs/formats.md``)."""
        result = self.identification
        identification = {
            "algorithm": result.algorithm,
            "objective_before_mm": result.written["before"].objective_mm,
            "objective_after_mm": result.written["after"].objective_mm,
            "pose_count": result.train_poses + result.holdout_poses,
            "data_sha256": result.data_sha256,
            "held_fixed": result.held,
            "length_references_mm": {ref.label(): ref.length_mm for ref in lengths},
            "validation_objective_mm": result.validation.objective_mm,
            "excluded_poses": [p.row for p in result.screening.excluded],  # 1-based pose numbers
            "predicted_accuracy": result.accuracy.file_table(),
        }
        return ParameterFile(result.parameters, arm_name, identification)

    def record_figures(self) -> dict[str, Any]:
        """What the record keeps of the figures: F before and after on each set of poses, F of
        the training fit on the held-out poses, the condition number, the bar errors, the
        predicted accuracy's headline figures and its method, and the verdict's."""
        result = self.identification
        figures = {
            **result.to_dict()["objective_mm"],
            "objective_before_mm": result.written["before"].objective_mm,
            "validation_objective_mm": result.validation.objective_mm,
            "condition_number": result.precision.condition_number,
            "length_errors_mm": result.written["after"].length_errors_mm,
        }
        return figures | self._prediction() | self.verdict.to_dict()

    def event_figures(self) -> dict[str, Any]:
        """Every figure the calibration's summary prints, by name, for its ``result`` event."""
        result = self.identification
        before, after = result.written["before"], result.written["after"]
        return {
            "objective_before_mm": before.objective_mm,
            "objective_after_mm": after.objective_mm,
            "parameters": [float(v) for v in result.parameters],
            "held": list(result.held),
            "algorithm": result.algorithm,
            "train_poses": result.train_poses,
            "holdout_poses": result.holdout_poses,
            "time_s": result.time_s,
            "objective_mm": result.to_dict()["objective_mm"],
            "validation_objective_mm": result.validation.objective_mm,
            "seats": [
                {
                    "seat": a.seat,
                    "poses": a.poses,
                    "mean_e_before_mm": b.error.mean,
                    "mean_e_after_mm": a.error.mean,
                    "max_e_before_mm": b.error.max,
                    "max_e_after_mm": a.error.max,
                    "two_sigma_before_mm": b.spat_2sigma_mm,
                    "two_sigma_after_mm": a.spat_2sigma_mm,
                }
                for b, a in zip(before.seats, after.seats, strict=True)
            ],
            "length_errors_mm": {
                "before": before.length_errors_mm,
                "after": after.length_errors_mm,
            },
            "condition_number": result.precision.condition_number,
            "std": dict(result.precision.std),
            "correlated": [list(c) for c in result.precision.correlated],
            "predicted_accuracy": self._prediction(),
            "notes": list(result.notes),
        }

    def _prediction(self) -> dict[str, Any]:
        """The predicted accuracy's headline figures, its method, coverage, volume, worst F and
        the parts of its worst figures (``history --compare`` says when two were predicted
        differently)."""
        accuracy = self.identification.accuracy.to_dict()
        parts = accuracy["parts"]
        out = {key: accuracy[key] for key in _HEADLINE} | {
            "prediction_method": accuracy["method_version"],
            "prediction_coverage": accuracy["coverage"],
            "prediction_volume": accuracy["volume"],
            "worst_f_um": accuracy["worst_f_um"],
        }
        for what in ("point", "f", "length"):
            if parts[what] is not None:
                out[f"worst_{what}_noise_um"] = parts[what]["worst_noise_um"]
                out[f"worst_{what}_bias_um"] = parts[what]["worst_bias_um"]
        return out
