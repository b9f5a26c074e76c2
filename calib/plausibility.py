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
"""

from __future__ import annotations

import numpy as np

from armcal.base.errors import IdentificationError
from armcal.calib.objective import seat_means
from armcal.calib.parameters import N_PARAMS, NAMES, UNITS
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference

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
