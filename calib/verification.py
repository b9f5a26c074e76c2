"""Verification of a parameter file at positions the fit did not use: the standards' figures.

Per verification seat, the ASME B89.4.22 single-point articulation figures of the tips computed
with the parameters under test: the largest deviation from the seat's mean point and
``2 sigma = 2 sqrt(sum E^2 / (N - 1))`` (:mod:`armcal.calib.metrics`). Per bar placement (two seats
a certified length apart), the length error: the distance between the two seats' mean tips minus
the certified length. A verification passes when every seat's largest deviation is within the
point tolerance and every length error within the length tolerance (the maximum permissible
errors, MPE). Pure computation: the capture and the files are the caller's.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from armcal.base.errors import ConfigError
from armcal.calib.metrics import seat_statistics
from armcal.calib.objective import seat_means
from armcal.calib.posedata import PoseData
from armcal.calib.residuals import LengthReference, ResidualModel

#: Fewest poses a verification seat needs: a largest deviation from a mean of fewer says little.
MIN_VERIFY_POSES = 5
#: A verification seat whose mean tip lies this close to a fit seat's is that seat (mm).
COINCIDENT_MM = 25.0


@dataclass(frozen=True)
class SeatVerification:
    """Single-point articulation of one verification seat (mm)."""

    seat: str
    poses: int
    max_deviation_mm: float
    two_sigma_mm: float
    passed: bool


@dataclass(frozen=True)
class LengthVerification:
    """One bar placement: measured minus certified length (mm)."""

    placement: str
    certified_mm: float
    measured_mm: float
    error_mm: float
    passed: bool


@dataclass(frozen=True)
class Coincidence:
    """A verification seat that lies on one of the fit's seats."""

    seat: str
    fit_seat: str
    distance_mm: float


@dataclass(frozen=True)
class Verification:
    """The figures, the tolerances they were judged against, and the verdict."""

    seats: tuple[SeatVerification, ...]
    lengths: tuple[LengthVerification, ...]
    tol_point_mm: float
    tol_length_mm: float

    @property
    def passed(self) -> bool:
        return all(s.passed for s in self.seats) and all(b.passed for b in self.lengths)

    def to_dict(self) -> dict:
        return {
            "passed": self.passed,
            "tol_point_mm": self.tol_point_mm,
            "tol_length_mm": self.tol_length_mm,
            "seats": [asdict(s) for s in self.seats],
            "lengths": [asdict(b) for b in self.lengths],
        }


def check_verification_data(data: PoseData, min_poses: int = MIN_VERIFY_POSES) -> None:
    """Refuse data with a seat of fewer than ``min_poses`` poses.

    :raises ConfigError: naming each such seat and its count.
    """
    counts = np.bincount(data.seat_index, minlength=len(data.seat_names))
    short = [
        f"{seat} ({n})" for seat, n in zip(data.seat_names, counts, strict=True) if n < min_poses
    ]
    if short:
        raise ConfigError(
            f"a verification needs at least {min_poses} poses per seat; too few in "
            f"{', '.join(short)}"
        )


def check_tolerances(tol_point_mm: float, tol_length_mm: float) -> None:
    """:raises ConfigError: a tolerance that is not a positive number of mm."""
    for name, tol in (("tol_point_mm", tol_point_mm), ("tol_length_mm", tol_length_mm)):
        if not tol > 0:
            raise ConfigError(f"{name} must be positive, got {tol!r}")


def verify(
    params: np.ndarray,
    data: PoseData,
    lengths: tuple[LengthReference, ...] = (),
    *,
    tol_point_mm: float,
    tol_length_mm: float,
) -> Verification:
    """The verification figures of ``params`` (27,) on ``data``, judged against the tolerances.

    :raises ConfigError: a seat with too few poses, a length naming a seat not in the data,
        or a tolerance that is not positive.
    """
    check_tolerances(tol_point_mm, tol_length_mm)
    check_verification_data(data)
    x = np.asarray(params, dtype=float)
    seats = tuple(
        SeatVerification(
            seat=s.seat,
            poses=s.poses,
            max_deviation_mm=s.spat_max_mm,
            two_sigma_mm=s.spat_2sigma_mm,
            passed=s.spat_max_mm <= tol_point_mm,
        )
        for s in seat_statistics(x, data)
    )
    errors = ResidualModel(data, lengths, x).length_errors(x)
    bars = tuple(
        LengthVerification(
            placement=ref.label(),
            certified_mm=ref.length_mm,
            measured_mm=ref.length_mm + errors[ref.label()],
            error_mm=errors[ref.label()],
            passed=abs(errors[ref.label()]) <= tol_length_mm,
        )
        for ref in lengths
    )
    return Verification(seats, bars, tol_point_mm, tol_length_mm)


def coincident_seats(
    params: np.ndarray, data: PoseData, fit_data: PoseData, radius_mm: float = COINCIDENT_MM
) -> list[Coincidence]:
    """Verification seats of ``data`` whose mean tip is within ``radius_mm`` of a seat of the
    fit's data ``fit_data`` (both computed with ``params``): not independent of the fit."""
    here = seat_means(params, data)[0]
    there = seat_means(params, fit_data)[0]
    distance = np.linalg.norm(here[:, None, :] - there[None, :, :], axis=2)  # (V, F)
    out = []
    for i, seat in enumerate(data.seat_names):
        j = int(np.argmin(distance[i]))
        if distance[i, j] <= radius_mm:
            out.append(Coincidence(seat, fit_data.seat_names[j], float(distance[i, j])))
    return out
