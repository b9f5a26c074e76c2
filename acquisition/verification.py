"""The verification workflow: a parameter file, poses in verification seats, the verdict, recorded.

The poses come from a capture in verification seats (the acquisition runner and its journal,
started by the command line) or from a pose file. The figures are
:mod:`armcal.calib.verification`'s. A verification is only independent of the fit when its seats are
not the fit's: with the fit's journal at hand, a verification seat lying on a fit seat is named in a
warning. The outcome is appended to the verification journal's ``verifications`` list.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from armcal.acquisition.journal import Journal, read_journal
from armcal.base.clock import utc_now
from armcal.base.errors import ConfigError
from armcal.base.figures import figure
from armcal.calib.paramfile import ParameterFile, read_parameter_file
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference
from armcal.calib.verification import (
    MIN_VERIFY_POSES,
    Coincidence,
    Verification,
    coincident_seats,
    verify,
)


@dataclass(frozen=True)
class VerificationOutcome:
    """The verdict on one parameter file, with what a reader must know about its independence."""

    params_path: str
    verification: Verification
    coincidences: tuple[Coincidence, ...]
    warnings: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict:
        return {
            "date": utc_now(),
            "params": self.params_path,
            **self.verification.to_dict(),
            "coincident_seats": [
                {"seat": c.seat, "fit_seat": c.fit_seat, "distance_mm": c.distance_mm}
                for c in self.coincidences
            ],
            "warnings": list(self.warnings),
        }


def parameters_for(path: str | Path, profile: ArmProfile) -> ParameterFile:
    """The parameter file at ``path``, refused when it belongs to another arm than ``profile``.

    :raises DataFileError: the file is missing or malformed.
    :raises ConfigError: the file's arm is not the profile's.
    """
    params = read_parameter_file(path)
    if params.arm_name != profile.name:
        raise ConfigError(
            f"{path}: a parameter file of arm {params.arm_name!r}, but the profile is "
            f"{profile.name!r} (give the arm's --profile)"
        )
    return params


def check_plan(
    seats: Sequence[str], poses_per_seat: int, lengths: tuple[LengthReference, ...]
) -> None:
    """Refuse, before any capture, a verification plan whose figures could not be computed.

    :raises ConfigError: too few poses per seat, a length naming a seat not captured.
    """
    if poses_per_seat < MIN_VERIFY_POSES:
        raise ConfigError(
            f"a verification needs at least {MIN_VERIFY_POSES} poses per seat "
            f"(--poses-per-seat {poses_per_seat})"
        )
    for ref in lengths:
        missing = [s for s in (ref.first, ref.second) if s not in seats]
        if missing:
            raise ConfigError(
                f"length {ref.label()} names seat {missing[0]}, which --seats "
                f"{','.join(seats)} does not capture"
            )


def verify_parameters(
    params_path: str | Path,
    params: ParameterFile,
    data: PoseData,
    lengths: tuple[LengthReference, ...],
    *,
    tol_point_mm: float,
    tol_length_mm: float,
    fit_journal: str | Path | None = None,
) -> VerificationOutcome:
    """Judge ``params`` on the verification poses ``data``; with the fit's journal, check that
    no verification seat is one of the fit's seats.

    :raises ConfigError: too few poses in a seat, a length naming a seat not in the data, a bad
        tolerance.
    :raises DataFileError: the fit's journal is malformed.
    """
    verification = verify(
        params.parameters, data, lengths, tol_point_mm=tol_point_mm, tol_length_mm=tol_length_mm
    )
    coincidences: list[Coincidence] = []
    warnings: list[str] = []
    if fit_journal is not None:
        fit_data = read_journal(fit_journal).pose_data()
        if fit_data.digest() != params.identification.get("data_sha256", fit_data.digest()):
            warnings.append(
                f"{fit_journal} holds other poses than those {params_path} was fitted on"
            )
        coincidences = coincident_seats(params.parameters, data, fit_data)
        warnings += [
            f"verification seat {c.seat} is {c.distance_mm:.1f} mm from the fit's seat "
            f"{c.fit_seat}: it is not independent of the calibration; verify in another seat"
            for c in coincidences
        ]
    return VerificationOutcome(str(params_path), verification, tuple(coincidences), tuple(warnings))


def record(journal: Journal, outcome: VerificationOutcome) -> None:
    """Append the outcome to the journal's verifications and save it (atomically)."""
    journal.verifications.append(outcome.to_dict())
    journal.save()


def outcome_lines(outcome: VerificationOutcome) -> list[str]:
    """The report: one line per seat and per bar placement, then the verdict."""
    v = outcome.verification
    lines = [f"verification of {outcome.params_path}"]
    for s in v.seats:
        lines.append(
            f"  seat {s.seat} ({s.poses} poses): largest deviation {s.max_deviation_mm * 1000:.1f}"
            f" um, 2 sigma {s.two_sigma_mm * 1000:.1f} um"
            f" (tolerance {v.tol_point_mm * 1000:.1f} um) {'pass' if s.passed else 'FAIL'}"
        )
    for b in v.lengths:
        lines.append(
            f"  length {b.placement}: {b.measured_mm:.4f} mm, certified {b.certified_mm:.4f} mm,"
            f" error {figure(b.error_mm * 1000, '+.1f')} um"
            f" (tolerance {v.tol_length_mm * 1000:.1f} um)"
            f" {'pass' if b.passed else 'FAIL'}"
        )
    lines += [f"warning: {w}" for w in outcome.warnings]
    worst = max((abs(b.error_mm) for b in v.lengths), default=None)
    spat = max(s.max_deviation_mm for s in v.seats)
    verdict = "PASSED" if v.passed else "FAILED"
    figures = f"largest deviation {spat * 1000:.1f} um"
    if worst is not None:
        figures += f", worst length error {worst * 1000:.1f} um"
    lines.append(f"verification {verdict}: {figures}")
    return lines
