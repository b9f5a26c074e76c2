"""Is it physically possible? Length references and written parameters against the profile.

A least-squares fit absorbs a wrong reference: told that seats 300 mm apart are 30 mm apart it
shrinks the arm (a2 = 39.5 mm, bounds 385 to 405) and reports a fine F. Two checks refuse that:

- **References, before the fit.** The nominal arm's distance D between two seats' mean tips can
  change, within the profile's bounds, by at most ``sum_i max(g_i * (upper_i - nominal_i),
  g_i * (lower_i - nominal_i))`` upward (the linearised maximum over the bounds box, g = dD/dp
  by central differences), and likewise downward. A reference outside ``D`` plus or minus
  :data:`NONLINEAR_SAFETY` times that change plus :data:`REFERENCE_NOISE_MM` is refused.
- **Parameters, after the fit.** Least squares is unbounded on purpose (a parameter absorbs a held
  partner across a bound), so a parameter slightly outside its bounds is a note; one outside by
  more than :data:`BOUND_MARGIN` of its bound width fails the run: nothing is written.
- **Consistency, after the fit** (:func:`check_consistency`). One reference sets the scale and
  cannot be checked against the poses; with two or more, each one's error at the fit is compared
  with the error the fit's own covariance predicts for it (``s^2 - J_k C J_k^T``, ``s`` the
  poses' residual noise): beyond :data:`CONSISTENCY_K` predicted deviations (and
  :data:`CONSISTENCY_FLOOR_MM`) a reference cannot be right (``A-B=300`` with ``C-B=301`` for two
  300 mm placements leaves +-0.44 mm against a few um). With three or more seats and a fit whose
  noise exceeds :data:`SUSPECT_NOISE_MM`, each seat is left out in turn: a seat without which the
  others fit :data:`SEAT_RATIO` times better, and which lies as much worse than they at that fit
  (a seat recorded on another arm, a loose cone), does not fit them. Either refuses the run:
  nothing is written.
"""

from __future__ import annotations

import numpy as np

from armcal.base.errors import IdentificationError
from armcal.calib.identifiability import covariance
from armcal.calib.kinematics import tip_points
from armcal.calib.leastsq import fit_least_squares
from armcal.calib.objective import seat_means
from armcal.calib.parameters import N_PARAMS, NAMES, UNITS
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference, ResidualModel

#: The linearised change is multiplied by this (curvature over +-10 degree angle bounds is far
#: below half the linear term: 2000 random arms within the Table 1 bounds changed a 300 mm
#: distance by -31 to +26 mm, the linear bound is -42 to +43 mm).
NONLINEAR_SAFETY = 1.5
#: Added to the allowed change (mm): the seats' mean tips are averages of noisy poses.
REFERENCE_NOISE_MM = 1.0
#: A written parameter outside its bounds by more than this share of the bound width fails.
#: Clean simulated captures (both profiles, 20 and 60 poses per seat, with and without a bar)
#: left every parameter within 0.01 of the width beyond its bounds; a bar given 3 % too long
#: (``A-B=310`` for 300 mm: every length scaled, a2 = 408.5 mm for bounds 385 to 405, 24 mm of
#: error at the reach) lies 0.17 beyond and must fail, so 0.5 was too lax.
BOUND_MARGIN = 0.1
#: Central-difference step of dD/dp (mm or degrees).
STEP = 1e-4
#: A length reference off at the fit by more than this many of its predicted standard
#: deviations cannot be right (clean simulated captures with two placements of one bar: below 3).
CONSISTENCY_K = 8.0
#: ... and by more than this (mm): what a bar's own certificate and the model leave.
CONSISTENCY_FLOOR_MM = 0.02
#: A fit whose poses' residual noise is below this (mm RMS) has no seat to suspect.
SUSPECT_NOISE_MM = 0.05
#: A seat whose leaving out makes the other seats fit this many times better, and which lies
#: this many times worse than they at their fit, does not fit them.
SEAT_RATIO = 4.0
#: ... and above theirs by this much (mm).
SEAT_FLOOR_MM = 0.02


def reference_range_mm(
    data: PoseData, profile: ArmProfile, ref: LengthReference
) -> tuple[float, float, float]:
    """The nominal distance between ``ref``'s seats, and the least and most plausible lengths."""
    i, j = data.seat_names.index(ref.first), data.seat_names.index(ref.second)
    steps = np.eye(N_PARAMS) * STEP
    x = profile.nominal[None] + np.concatenate([np.zeros((1, N_PARAMS)), steps, -steps])
    means = seat_means(x, data)
    dist = np.linalg.norm(means[:, i] - means[:, j], axis=1)
    grad = (dist[1 : N_PARAMS + 1] - dist[N_PARAMS + 1 :]) / (2 * STEP)
    ends = np.stack(
        [grad * (profile.upper - profile.nominal), grad * (profile.lower - profile.nominal)]
    )
    up, down = ends.max(axis=0).sum(), ends.min(axis=0).sum()
    nominal = float(dist[0])
    return (
        nominal,
        nominal + NONLINEAR_SAFETY * down - REFERENCE_NOISE_MM,
        nominal + NONLINEAR_SAFETY * up + REFERENCE_NOISE_MM,
    )


def check_references(
    data: PoseData, profile: ArmProfile, lengths: tuple[LengthReference, ...]
) -> None:
    """Refuse a length reference no arm within the profile's bounds could show.

    Raises:
        IdentificationError: naming the reference, its length and the nominal distance.
    """
    for ref in lengths:
        nominal, low, high = reference_range_mm(data, profile, ref)
        if not low <= ref.length_mm <= high:
            raise IdentificationError(
                f"length reference {ref.label()} = {ref.length_mm:g} mm is impossible: with the "
                f"nominal arm the seats' mean tips are {nominal:.3f} mm apart, and no arm within "
                f"the profile's bounds puts them outside {low:.1f} to {high:.1f} mm; check the "
                "bar's length (in mm) and which seats it joins"
            )


def check_parameter_bounds(x: np.ndarray, profile: ArmProfile, free: np.ndarray) -> str | None:
    """A note naming free parameters a little outside their bounds (None when none are).

    Raises:
        IdentificationError: a parameter outside by more than :data:`BOUND_MARGIN` of its width.
    """
    width = profile.upper - profile.lower
    beyond = np.maximum(profile.lower - x, x - profile.upper)
    far = [i for i in free if beyond[i] > BOUND_MARGIN * width[i]]
    if far:
        listed = ", ".join(
            f"{NAMES[i]} = {x[i]:.4g} {UNITS[i]} (bounds {profile.lower[i]:g} to "
            f"{profile.upper[i]:g})"
            for i in far
        )
        raise IdentificationError(
            f"the fit put {listed}: beyond the bounds by more than {BOUND_MARGIN:.0%} of their "
            "width, which no real arm of this profile has; nothing written. Check the length "
            "references, the seat labels and the profile, or capture more varied poses"
        )
    outside = [NAMES[i] for i in free if beyond[i] > 0]
    if not outside:
        return None
    return (
        f"outside the profile bounds: {', '.join(outside)} (each absorbs a held parameter, "
        "see the correlated pairs; or a length reference is a little off)"
    )


def check_consistency(
    model: ResidualModel, z: np.ndarray, jac: np.ndarray, residuals: np.ndarray
) -> None:
    """Refuse length references, or a seat, that cannot be right at the fit ``z`` of ``model``
    (``jac``, ``residuals`` there; the module docstring says how each is judged).

    Raises:
        IdentificationError: naming the references or the seat, and their residuals.
    """
    data = model.data
    n_pose = 3 * len(data)
    pose_r = residuals[:n_pose]
    dof = max(n_pose - 3 * len(data.seat_names) - jac.shape[1], 1)
    noise_mm = float(np.sqrt(pose_r @ pose_r / dof))
    if len(model.lengths) >= 2:
        cov, s2, _ = covariance(jac, residuals, 3 * len(data.seat_names), noise_mm=noise_mm)
        rows = jac[n_pose:]
        fitted_var = np.einsum("ki,ij,kj->k", rows, cov, rows)
        weights = model.length_weights
        std_mm = np.sqrt(np.maximum(s2 - fitted_var, 1e-6 * s2)) / weights
        error_mm = residuals[n_pose:] / weights
        bad = np.abs(error_mm) > np.maximum(CONSISTENCY_K * std_mm, CONSISTENCY_FLOOR_MM)
        if bad.any():
            listed = ", ".join(
                f"{ref.label()} = {ref.length_mm:g} mm (off by {error_mm[k] * 1000:+.0f} um)"
                for k, ref in enumerate(model.lengths)
                if bad[k]
            )
            worst = float(np.max(std_mm[bad])) * 1000
            raise IdentificationError(
                f"length references that cannot all be right: {listed} at the fit, where its "
                f"covariance predicts about {worst:.1f} um; check each bar's length (in mm) and "
                "which seats it joins; nothing written"
            )
    if len(data.seat_names) < 3 or noise_mm <= SUSPECT_NOISE_MM:
        return
    misfit = _misfit_seat(model, z, noise_mm)
    if misfit is not None:
        seat, mine, others = misfit
        raise IdentificationError(
            f"seat {seat} does not fit the others: fitted without it, the other seats' poses "
            f"lie {others * 1000:.1f} um (RMS) from their means and seat {seat}'s "
            f"{mine * 1000:.1f} um (with it: {noise_mm * 1000:.1f} um); poses from another arm, a "
            f"loose cone or a wrong seat label: recapture seat {seat}; nothing written"
        )


def _misfit_seat(
    model: ResidualModel, z: np.ndarray, noise_mm: float
) -> tuple[str, float, float] | None:
    """The seat whose leaving out makes the rest fit :data:`SEAT_RATIO` times better, and
    which lies that much worse than the rest at their fit: (seat, its RMS, the rest's RMS)."""
    data = model.data
    worst: tuple[str, float, float] | None = None
    for i, seat in enumerate(data.seat_names):
        rest = data.subset(data.seat_index != i)
        refs = tuple(r for r in model.lengths if seat not in (r.first, r.second))
        fit = ResidualModel(rest, refs, base=model.base, free=model.free)
        x = fit.full(fit_least_squares(fit, z).x)[0]
        dev = fit.residuals_batch(x[None])[0][: 3 * len(rest)]
        others = float(np.sqrt(np.mean(dev**2)))
        tips = tip_points(x, data.readings_deg[data.seat_index == i])[0]
        mine = float(np.sqrt(np.mean((tips - tips.mean(axis=0)) ** 2)))
        if (
            noise_mm > SEAT_RATIO * others
            and mine > SEAT_RATIO * others
            and mine - others > SEAT_FLOOR_MM
            and (worst is None or others < worst[2])
        ):
            worst = (seat, mine, others)
    return worst
