"""The report document: every figure of a calibration, as plain JSON-ready values.

Built from an :class:`armcal.calib.identify.Identification`, the pose data and the profile; per-pose
errors are recomputed here (the result keeps only their statistics) so that the plots and the
JSON show the same numbers. No plotting and no I/O: :mod:`armcal.report.writer` does those.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import armcal
from armcal.base.clock import utc_now
from armcal.calib.identify import Identification
from armcal.calib.metrics import seat_statistics
from armcal.calib.objective import deviations
from armcal.calib.parameters import NAMES, UNITS
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile

FORMAT = "armcal-report"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class Header:
    """Who, what and when: the top of the report."""

    arm: str
    profile: str
    #: The six encoders' serial numbers (None where a node did not say), or None: not read.
    encoder_serials: tuple[int | None, ...] | None = None
    operator: str | None = None
    date_utc: str = ""
    #: The poses came from the simulator: the report says SIMULATED on every page.
    simulated: bool = False
    #: The temperature entered (degrees Celsius), or None: not recorded.
    temperature_c: float | None = None

    def to_dict(self, data_sha256: str, verdict: str) -> dict[str, Any]:
        return {
            "arm": self.arm,
            "profile": self.profile,
            "encoder_serials": None if self.encoder_serials is None else list(self.encoder_serials),
            "date_utc": self.date_utc or utc_now(),
            "operator": self.operator,
            "software_version": armcal.__version__,
            "data_sha256": data_sha256,
            "verdict": verdict,
            "certificate": None,  # the record's certificate number, set when it is written
            "simulated": self.simulated,
            "temperature_c": self.temperature_c,
        }


def per_pose(params: np.ndarray, data: PoseData) -> tuple[np.ndarray, np.ndarray]:
    """Deviations ``p_k - mean(p)`` (N, 3) and their norms E (N,) of one parameter vector, mm."""
    dev = deviations(params, data)[0]
    return dev, np.linalg.norm(dev, axis=1)


def parameter_rows(result: Identification, nominal: np.ndarray) -> list[dict[str, Any]]:
    """One row per parameter: nominal, identified, change, 1-sigma std (None when held)."""
    rows = []
    for i, name in enumerate(NAMES):
        held = name in result.held
        rows.append(
            {
                "name": name,
                "unit": UNITS[i],
                "nominal": float(nominal[i]),
                "identified": float(result.parameters[i]),
                "change": float(result.parameters[i] - nominal[i]),
                "std": None if held else result.precision.std.get(name),
                "held": held,
            }
        )
    return rows


def calibration_verdict(result: Identification) -> str:
    """One line: how far F came down and whether held-out poses confirmed it."""
    before = result.written["before"].objective_mm
    after = result.written["after"].objective_mm
    if result.holdout_poses:
        ev = result.after["holdout"]
        check = f"validated on {result.holdout_poses} held-out poses (F {ev.objective_mm:.4f} mm)"
    else:
        check = "not validated: no poses held out"
    return f"calibrated: F {before:.4f} mm -> {after:.4f} mm; {check}"


def calibration_report(
    result: Identification,
    data: PoseData,
    profile: ArmProfile,
    header: Header,
    *,
    files: Mapping[str, str | None] | None = None,
    change: Mapping[str, Any] | None = None,
    verification: Mapping[str, Any] | None = None,
    judgement: str | None = None,
) -> dict[str, Any]:
    """The report document of one calibration (format in ``docs/formats.md``) on ``data``,
    the poses the fit used.

    ``change`` is what :mod:`armcal.records` found against the arm's previous calibration,
    ``verification`` a verification's results; both None when there are none. ``judgement``
    (``PASS - ...``, the API's verdict) leads the header's verdict.
    """
    verdict = calibration_verdict(result)
    if judgement is not None:
        verdict = f"{judgement}; {verdict}"
    if change and change.get("changed"):
        verdict += f"; {change['message']}"
    if verification is not None:
        verdict += "; verification " + ("passed" if verification["passed"] else "FAILED")
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": "calibration",
        "header": header.to_dict(result.data_sha256, verdict),
        "identification": {
            "algorithm": result.algorithm,
            "train_poses": result.train_poses,
            "holdout_poses": result.holdout_poses,
            "objective_mm": result.to_dict()["objective_mm"],
            "condition_number": result.precision.condition_number,
            "held_fixed": list(result.held),
            "scale_held_by": result.scale_held_by,
            "correlated": [list(p) for p in result.precision.correlated],
            "length_errors_mm": {
                "before": result.written["before"].length_errors_mm,
                "after": result.written["after"].length_errors_mm,
            },
            "time_s": result.time_s,
            "screening": result.screening.to_dict(),
            "notes": list(result.notes),
        },
        **pose_sections(profile.nominal, result.parameters, data),
        "parameters": parameter_rows(result, profile.nominal),
        "accuracy": result.accuracy.to_dict(),
        "verification": None if verification is None else dict(verification),
        "change": None if change is None else dict(change),
        "files": dict(files or {}),
        "length_standards": [],
        "plots": [],
    }


def pose_sections(before: np.ndarray, after: np.ndarray, data: PoseData) -> dict[str, Any]:
    """``seats`` (statistics of each seat) and ``poses`` (E and deviations of every pose) of
    two parameter vectors on ``data``: the report's before and after."""
    dev_before, e_before = per_pose(before, data)
    dev_after, e_after = per_pose(after, data)
    stats = zip(seat_statistics(before, data), seat_statistics(after, data), strict=True)
    return {
        "seats": [
            {"seat": b.seat, "poses": b.poses, "before": b.to_dict(), "after": a.to_dict()}
            for b, a in stats
        ],
        "poses": {
            "seat": [str(s) for s in data.seats],
            "error_before_mm": _floats(e_before),
            "error_after_mm": _floats(e_after),
            "deviation_before_mm": [_floats(d) for d in dev_before],
            "deviation_after_mm": [_floats(d) for d in dev_after],
        },
    }


def verification_checks(verification: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One check per figure of a :meth:`armcal.calib.verification.Verification.to_dict`: each seat's
    largest deviation against the point tolerance, each bar's |error| against the length one."""
    point_um, length_um = verification["tol_point_mm"] * 1e3, verification["tol_length_mm"] * 1e3
    checks = [
        {
            "name": f"seat {s['seat']} largest deviation",
            "error_um": s["max_deviation_mm"] * 1e3,
            "limit_um": point_um,
            "passed": s["passed"],
        }
        for s in verification.get("seats", [])
    ]
    checks += [
        {
            "name": f"bar {b['placement']} length error",
            "error_um": abs(b["error_mm"]) * 1e3,
            "limit_um": length_um,
            "passed": b["passed"],
        }
        for b in verification.get("lengths", [])
    ]
    return checks


def verification_report(
    verification: Mapping[str, Any],
    parameters: np.ndarray,
    data: PoseData,
    profile: ArmProfile,
    header: Header,
) -> dict[str, Any]:
    """The report of a verification: nominal ("before") and the verified parameters
    ("after") on the verification poses, and every check against its tolerance."""
    passed = bool(verification["passed"])
    checks = verification_checks(verification)
    failed = [c["name"] for c in checks if not c["passed"]]
    verdict = "verification passed" if passed else "verification FAILED: " + ", ".join(failed)
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": "verification",
        "header": header.to_dict(data.digest(), verdict),
        "identification": None,
        **pose_sections(profile.nominal, np.asarray(parameters, dtype=float), data),
        "parameters": [],
        "accuracy": None,
        "verification": {**verification, "checks": checks},
        "change": None,
        "files": {},
        "length_standards": [],
        "plots": [],
    }


def _floats(values: Sequence[float] | np.ndarray) -> list[float]:
    return [float(v) for v in values]
