"""Poses that do not belong to their seat: found, excluded from the fit and named, never silently.

One probe that slipped out of its cone, one encoder glitch or one pose filed under the wrong seat
is enough to spoil a least-squares fit (a joint 4 reading off by 1 degree among 320 poses took the
error at new points from 5 um to 0.23 mm). The rule, applied before the identification:

1. **Seat labels** (no fit needed). Every pose's tip with the nominal parameters; a seat's centre
   is the coordinate-wise median of its poses' tips. A pose more than :data:`SEAT_RADIUS_MM` from
   its own seat's centre is excluded: as a wrong seat label when it lies within that radius of
   another seat's centre (named), else as off seat. Nominal errors are a few mm, seats hundreds
   of mm apart.
2. **The length references** are checked against the remaining poses
   (:func:`armcal.calib.plausibility.check_references`) before any fit uses them.
3. **Robust fit**: least squares from nominal, then again with scipy's ``soft_l1`` loss whose
   scale is :data:`ROBUST_SCALE` times the fit's own noise estimate, so that no single pose can
   pull the parameters far.
4. **Residual test**, iterated until the excluded set no longer changes (at most
   :data:`MAX_ROUNDS`): every pose's distance E from its seat's mean tip (the mean over kept
   poses) at the current fit; the per-axis noise ``sigma = sqrt(median(E^2) / 2.366)`` over the
   kept poses (2.366 is the median of a chi-square with 3 degrees of freedom: robust to the
   outliers themselves); a pose is an outlier when ``E > max(OUTLIER_SIGMAS * sigma,
   OUTLIER_FLOOR_MM)``; refit by least squares on the rest.
5. A seat that needed more than :data:`MAX_EXCLUDED_SHARE` of its poses excluded is refused: its
   capture is not to be trusted, recapture it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import least_squares

from armcal.base.errors import IdentificationError
from armcal.calib.kinematics import tip_points
from armcal.calib.leastsq import fit_least_squares
from armcal.calib.plausibility import check_references
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference, ResidualModel
from armcal.calib.subset import SWARM_POSES_PER_SEAT, representative

#: A pose whose nominal tip is farther than this from its seat's centre is not in that seat.
SEAT_RADIUS_MM = 25.0
#: soft_l1 scale of the robust fit, in units of the per-axis noise estimate.
ROBUST_SCALE = 2.0
#: A pose farther than this many noise sigmas from its seat's mean is an outlier. The noise is
#: not the same in every pose (an encoder's noise moves the tip by its lever arm): in 30 clean
#: simulated captures (7000 poses, both profiles, 20 to 160 poses per seat) the farthest pose lay
#: at 5.9 sigma, so 8 leaves a margin and still catches a 0.04 mm slip.
OUTLIER_SIGMAS = 8.0
#: ... and never one within this distance (mm): below any arm's single-point repeatability, it
#: cannot spoil a fit (and noise-free simulations would otherwise exclude rounding noise).
OUTLIER_FLOOR_MM = 0.01
#: A seat that loses more than this share of its poses is refused.
MAX_EXCLUDED_SHARE = 0.05
#: Rounds of the residual test at most (it settles in two or three).
MAX_ROUNDS = 8
#: Median of a chi-square distribution with 3 degrees of freedom.
CHI2_3_MEDIAN = 2.3660


@dataclass(frozen=True)
class ExcludedPose:
    """A pose left out of the fit, and why."""

    #: 1-based: the pose file's row after the header, the journal's pose number.
    row: int
    seat: str
    #: Distance of its tip from its seat's mean (mm): at nominal for a label, at the fit else.
    residual_mm: float
    #: "outlier", "seat label" (it lies in seat ``lies_in``) or "off seat".
    reason: str
    lies_in: str | None = None

    def describe(self) -> str:
        where = f"pose {self.row} (seat {self.seat})"
        if self.reason == "seat label":
            return (
                f"{where}: labelled {self.seat} but its tip lies in seat {self.lies_in} "
                f"({self.residual_mm:.1f} mm from seat {self.seat}'s centre): relabel or drop it"
            )
        if self.reason == "off seat":
            return f"{where}: off seat, its tip {self.residual_mm:.1f} mm from the seat's centre"
        return f"{where}: outlier, its tip {self.residual_mm:.4f} mm from the seat's mean"

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Screening:
    """What :func:`screen_poses` kept (indices into the data) and excluded."""

    kept: np.ndarray
    excluded: list[ExcludedPose]
    #: Per-axis noise estimate (mm) at the final fit, and the outlier threshold derived from it.
    noise_mm: float
    threshold_mm: float

    def notes(self) -> list[str]:
        """What a report says: the rule's threshold and each excluded pose (none: nothing)."""
        if not self.excluded:
            return []
        total = len(self.kept) + len(self.excluded)
        rules = []  # the rules that excluded something, so none is read as the reason for another
        if any(p.reason != "outlier" for p in self.excluded):
            rules.append(
                f"with the nominal arm a tip more than {SEAT_RADIUS_MM:g} mm from its seat's "
                "centre is not in that seat"
            )
        if any(p.reason == "outlier" for p in self.excluded):
            rules.append(
                f"an outlier lies farther than {self.threshold_mm:.4f} mm from its seat's mean: "
                f"{OUTLIER_SIGMAS:g} x the noise sigma {self.noise_mm:.4f} mm, at least "
                f"{OUTLIER_FLOOR_MM:g} mm"
            )
        rule = (
            f"{len(self.excluded)} of {total} poses excluded from the fit ({'; '.join(rules)}; "
            "poses counted from 1 in the order of the pose file or journal, blank lines skipped)"
        )
        return [rule, *(f"excluded {p.describe()}" for p in self.excluded)]

    def to_dict(self) -> dict:
        return {
            "excluded_poses": [p.to_dict() for p in self.excluded],
            "outlier_noise_mm": self.noise_mm,
            "outlier_threshold_mm": self.threshold_mm,
        }


def screen_poses(
    data: PoseData,
    profile: ArmProfile,
    lengths: tuple[LengthReference, ...],
    free_for: Callable[[PoseData], np.ndarray],
) -> Screening:
    """Apply the module's rule to ``data``; ``free_for(data)`` gives the free parameter indices.

    Raises:
        IdentificationError: a length reference the arm cannot explain, or a seat that lost
            more than :data:`MAX_EXCLUDED_SHARE` of its poses (named, with what to recapture).
    """
    kept, excluded = seat_label_check(data, profile.nominal)
    _check_share(data, excluded)
    check_references(data.subset(kept), profile, lengths)
    free = free_for(data.subset(kept))
    labelled = ~kept
    x, sigma = _robust_fit(data, kept, profile, lengths, free)
    for _ in range(MAX_ROUNDS):
        e = seat_distances(x, data, kept)
        sigma = _noise_mm(e[kept])
        threshold = max(OUTLIER_SIGMAS * sigma, OUTLIER_FLOOR_MM)
        trial = ~labelled & (e <= threshold)
        outliers = [
            ExcludedPose(int(k) + 1, str(data.seats[k]), float(e[k]), "outlier")
            for k in np.flatnonzero(~trial & ~labelled)
        ]
        _check_share(data, excluded + outliers)
        if np.array_equal(trial, kept):
            break
        kept = trial
        x = _fit(data.subset(kept), lengths, profile, free, x)
    every = sorted(excluded + outliers, key=lambda p: p.row)
    return Screening(np.flatnonzero(kept), every, sigma, threshold)


def seat_label_check(data: PoseData, nominal: np.ndarray) -> tuple[np.ndarray, list[ExcludedPose]]:
    """Step 1 of the rule: (N,) kept mask and the poses whose nominal tip is not in their seat."""
    tips = tip_points(nominal, data.pose_set)[0]
    centres = np.array(
        [np.median(tips[data.seat_index == c], axis=0) for c in range(len(data.seat_names))]
    )
    to_centres = np.linalg.norm(tips[:, None, :] - centres[None], axis=2)  # (N, C)
    own = to_centres[np.arange(len(data)), data.seat_index]
    excluded = []
    for k in np.flatnonzero(own > SEAT_RADIUS_MM):
        others = to_centres[k].copy()
        others[data.seat_index[k]] = np.inf
        near = int(np.argmin(others))
        lies_in = data.seat_names[near] if others[near] <= SEAT_RADIUS_MM else None
        reason = "off seat" if lies_in is None else "seat label"
        excluded.append(
            ExcludedPose(int(k) + 1, str(data.seats[k]), float(own[k]), reason, lies_in)
        )
    return own <= SEAT_RADIUS_MM, excluded


def seat_distances(x: np.ndarray, data: PoseData, kept: np.ndarray) -> np.ndarray:
    """(N,) distance (mm) of every pose's tip from the mean tip of its seat's kept poses."""
    tips = tip_points(x, data.pose_set)[0]
    means = np.array(
        [tips[kept & (data.seat_index == c)].mean(axis=0) for c in range(len(data.seat_names))]
    )
    return np.linalg.norm(tips - means[data.seat_index], axis=1)


def _robust_fit(
    data: PoseData,
    kept: np.ndarray,
    profile: ArmProfile,
    lengths: tuple[LengthReference, ...],
    free: np.ndarray,
) -> tuple[np.ndarray, float]:
    """Step 3: least squares from nominal, then soft_l1 scaled by the noise it leaves. With
    many poses the first fit starts from one on the swarm's subset (:mod:`armcal.calib.subset`): the
    same minimum in a few iterations on all poses instead of a dozen."""
    start = profile.nominal
    few = representative(data.subset(kept), SWARM_POSES_PER_SEAT, seed=0)
    if len(few) < kept.sum():
        start = _fit(data.subset(kept).subset(few), lengths, profile, free, start)
    x = _fit(data.subset(kept), lengths, profile, free, start)
    sigma = _noise_mm(seat_distances(x, data, kept)[kept])
    model = ResidualModel(data.subset(kept), lengths, base=profile.nominal.copy(), free=free)
    if sigma > 0:
        fit = least_squares(
            model.residuals,
            x[free],
            jac=model.jacobian,
            method="trf",
            loss="soft_l1",
            f_scale=ROBUST_SCALE * sigma,
            x_scale="jac",
            max_nfev=100,
        )
        x = model.full(fit.x)[0]
    return x, sigma


def _fit(
    data: PoseData,
    lengths: tuple[LengthReference, ...],
    profile: ArmProfile,
    free: np.ndarray,
    start: np.ndarray,
) -> np.ndarray:
    model = ResidualModel(data, lengths, base=profile.nominal.copy(), free=free)
    return model.full(fit_least_squares(model, start[free]).x)[0]


def _noise_mm(e: np.ndarray) -> float:
    """Per-axis noise sigma (mm) from 3-D distances, robust to a few large ones."""
    return float(np.sqrt(np.median(e * e) / CHI2_3_MEDIAN))


def _check_share(data: PoseData, excluded: list[ExcludedPose]) -> None:
    for seat in data.seat_names:
        mine = [p for p in excluded if p.seat == seat]
        n = int(np.sum(data.seats == seat))
        if len(mine) > MAX_EXCLUDED_SHARE * n:
            rows = ", ".join(str(p.row) for p in mine[:10]) + (", ..." if len(mine) > 10 else "")
            raise IdentificationError(
                f"seat {seat}: {len(mine)} of its {n} poses do not fit the others (more than "
                f"{MAX_EXCLUDED_SHARE:.0%} would have to be excluded: poses {rows}); recapture "
                f"seat {seat} (is the probe seated, the cone clean, every encoder sound?)"
            )
