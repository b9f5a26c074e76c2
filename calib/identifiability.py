"""Which parameters the data can see, found from the data's own Jacobian.

A single cone cannot identify all 27 parameters: a rigid motion of the base, ``d6 + lz``, the
parallel joints' ``d2 + d3 + d4``, ``theta0_6`` when the probe lies on the joint 6 axis, and the
global scale leave the spread unchanged (notes, section 3). Rather than a fixed list, armcal takes
the singular value decomposition of a Jacobian of the data, calls the directions below ``tol``
times the largest singular value unseen, and holds at nominal, in :data:`HOLD_PREFERENCE` order,
parameters that lie in the unseen subspace until every unseen direction is pinned. Other arms and
pose sets thus give fewer or more held parameters. :func:`exact_held` finds the exact blind
directions and the scale (shared by the identification and the accuracy prediction); the weak
ones at a first fit are :mod:`armcal.calib.identify`'s business. :func:`covariance` is the fit's
parameter covariance, for the reported precision and the accuracy prediction alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armcal.calib.parameters import IS_ANGLE, NAMES
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference, ResidualModel

#: Which parameter of a degenerate group is held first: base frame, then the joint 6 zero, then
#: the offsets along parallel axes, then the rest from the tip backwards.
HOLD_PREFERENCE: tuple[str, ...] = (
    "a0", "d1", "alpha0", "theta0_1", "theta0_6", "d6", "d3", "d4",
    *[n for n in reversed(NAMES) if n not in
      ("a0", "d1", "alpha0", "theta0_1", "theta0_6", "d6", "d3", "d4")],
)  # fmt: skip

#: Relative singular value (unit-norm columns) below which a direction is exactly unseen: exact
#: degeneracies sit at 1e-8 and below; directions a generic point only just reveals (joints 2 to
#: 4 made slightly non-parallel) from 1e-7 up, and the weak test at the first fit judges those.
EXACT_TOL = 1e-7


#: A column this small relative to the largest is rounding noise of the finite differences (a
#: parameter with no effect at all), not a direction to normalise up to unit length.
ZERO_COLUMN = 1e-8


def normalised(jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns scaled to unit norm and the norms; columns with no effect become zero."""
    norms = np.linalg.norm(jac, axis=0)
    live = norms > ZERO_COLUMN * norms.max() if norms.size else norms > 0
    return np.where(live, jac / np.where(live, norms, 1.0), 0.0), norms


#: A parameter is held for a set of unseen directions only if it really lies in them: the
#: smallest singular value of the held parameters' rows of the unseen basis must exceed this.
MIN_COMPONENT = 0.3


def choose_held(jac: np.ndarray, columns: list[int], tol: float) -> list[int]:
    """Parameters (indices into the 27) to hold so that the rest see only seen directions.

    ``jac`` has one column per entry of ``columns``. Directions whose singular value is at most
    ``tol`` times the largest are unseen; for them, parameters are taken in
    :data:`HOLD_PREFERENCE` order when they lie in the unseen subspace (see
    :data:`MIN_COMPONENT`), so that holding them pins every unseen direction and nothing else.
    """
    if jac.size == 0:
        return list(columns)
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    if jac.shape[0] < jac.shape[1]:
        raise ValueError("fewer residuals than parameters: every direction cannot be judged")
    unseen = vt[s <= tol * s[0]].T  # (n, k) basis of the unseen directions
    k = unseen.shape[1]
    order = sorted(range(len(columns)), key=lambda c: HOLD_PREFERENCE.index(NAMES[columns[c]]))
    held: list[int] = []
    for c in order:
        if len(held) == k:
            break
        trial = [*held, c]
        if np.linalg.svd(unseen[trial], compute_uv=False)[-1] > MIN_COMPONENT:
            held = trial
    return [columns[c] for c in held]


def generic_point(profile: ArmProfile) -> np.ndarray:
    """Nominal nudged by 2 % of each half width: breaks the accidental symmetries of the
    nominal design (exact zeros and right angles) that a real arm does not have."""
    rng = np.random.default_rng(20231)
    x = profile.nominal + rng.uniform(-0.02, 0.02, 27) * profile.half_width
    return np.clip(x, profile.lower, profile.upper)


def exact_held(
    data: PoseData, profile: ArmProfile, lengths: tuple[LengthReference, ...]
) -> tuple[list[int], str | None]:
    """Parameters no data of this kind can see, and the length that holds the scale.

    The exact blind directions of the objective at :func:`generic_point` (rigid motions of the
    base, ``d6 + lz``, parallel joint offsets), then, without a length reference, the longest
    nominal length still free (lengths come out relative to it). With a reference the scale is
    identified and the second value is None.
    """
    xg = generic_point(profile)
    everything = ResidualModel(data, lengths, base=xg, free=np.arange(27))
    held = choose_held(normalised(everything.distance_jacobian(xg))[0], list(range(27)), EXACT_TOL)
    if lengths:
        return held, None
    lengths_idx = [i for i in range(27) if not IS_ANGLE[i] and i not in held]
    longest = max(lengths_idx, key=lambda i: abs(profile.nominal[i]))
    return [*held, longest], NAMES[longest]


@dataclass(frozen=True)
class Uncertainty:
    """Precision of a fit: 1-sigma std of each free parameter (mm or degrees), correlations."""

    std: dict[str, float]
    correlated: list[tuple[str, str, float]]
    condition_number: float
    residual_rms_mm: float


def covariance(
    jac: np.ndarray, residuals: np.ndarray, dof_lost: int, noise_mm: float | None = None
) -> tuple[np.ndarray, float, float]:
    """Covariance ``s^2 (J^T J)^-1`` of the free parameters at a fit, with ``s^2`` the residual
    variance (or ``noise_mm`` squared when given); returns it, s^2 and the condition number.

    ``dof_lost`` counts residual components that are not independent (3 per seat: the mean).
    Directions at most :data:`EXACT_TOL` of the largest (unit-norm columns) are exact
    equivalences of the residuals: they get no variance (a pseudo-inverse) rather than infinity.
    """
    dof = max(len(residuals) - dof_lost - jac.shape[1], 1)
    s2 = float(residuals @ residuals) / dof if noise_mm is None else float(noise_mm) ** 2
    # the eigenvalues of the (n, n) normal matrix are the squared singular values of the tall
    # Jacobian: an SVD of (3N, n) took 35 ms at 4000 poses, this a fraction of a millisecond
    cov, condition = covariance_of_normal(jac.T @ jac, s2)
    return cov, s2, condition


def covariance_of_normal(normal: np.ndarray, s2: float) -> tuple[np.ndarray, float]:
    """:func:`covariance` from the normal matrix ``J^T J`` (n, n) and ``s^2``: what a guide's
    what-if changes by adding poses' rows, without a Jacobian of every pose again. Returns the
    covariance and the condition number."""
    norms = np.sqrt(np.clip(np.diag(normal), 0.0, None))
    live = norms > ZERO_COLUMN * norms.max() if norms.size else norms > 0
    inv_norms = np.where(live, 1.0 / np.where(live, norms, 1.0), 0.0)
    w, v = np.linalg.eigh(normal * np.outer(inv_norms, inv_norms))
    seen = w > EXACT_TOL**2 * w[-1]
    cov_scaled = (v[:, seen] / w[seen]) @ v[:, seen].T
    cov = cov_scaled * np.outer(inv_norms, inv_norms) * s2
    condition = float(np.sqrt(w[-1] / w[0])) if w[0] > 0 else float("inf")
    return cov, condition


def uncertainty(
    jac: np.ndarray, residuals: np.ndarray, free: list[int], dof_lost: int, threshold: float = 0.9
) -> Uncertainty:
    """Standard deviations and strongly correlated pairs (|correlation| above ``threshold``) of
    the free parameters, from :func:`covariance`."""
    cov, _, condition = covariance(jac, residuals, dof_lost)
    std = np.sqrt(np.diag(cov))
    corr = cov / np.outer(std, std)
    names = [NAMES[i] for i in free]
    pairs = [
        (names[i], names[j], float(corr[i, j]))
        for i in range(len(free))
        for j in range(i + 1, len(free))
        if abs(corr[i, j]) > threshold
    ]
    return Uncertainty(
        std=dict(zip(names, map(float, std), strict=True)),
        correlated=sorted(pairs, key=lambda p: -abs(p[2])),
        condition_number=condition,
        residual_rms_mm=float(np.sqrt(np.mean(residuals**2))),
    )
