"""Which parameters the data can see, found from the data's own Jacobian.

A single cone cannot identify all 27 parameters: a rigid motion of the base, ``d6 + lz``, the
parallel joints' ``d2 + d3 + d4``, ``theta0_6`` when the probe lies on the joint 6 axis, and the
global scale leave the spread unchanged (notes, section 3). Rather than a fixed list, armcal takes
the singular value decomposition of a Jacobian of the data (which one, and at which point, is
:mod:`calib.identify`'s business), calls the directions below ``tol`` times the largest singular
value unseen, and holds at nominal, in :data:`HOLD_PREFERENCE` order, parameters that lie in the
unseen subspace until every unseen direction is pinned. Other arms and pose sets thus give fewer
or more held parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.parameters import NAMES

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


@dataclass(frozen=True)
class Uncertainty:
    """Precision of a fit: 1-sigma std of each free parameter (mm or degrees), correlations."""

    std: dict[str, float]
    correlated: list[tuple[str, str, float]]
    condition_number: float
    residual_rms_mm: float


def uncertainty(
    jac: np.ndarray, residuals: np.ndarray, free: list[int], dof_lost: int, threshold: float = 0.9
) -> Uncertainty:
    """Covariance ``s^2 (J^T J)^-1`` at a fit, with ``s^2`` from the residuals.

    ``dof_lost`` counts residual components that are not independent (3 per seat: the mean).
    Pairs with |correlation| above ``threshold`` are listed.
    """
    dof = max(len(residuals) - dof_lost - len(free), 1)
    s2 = float(residuals @ residuals) / dof
    scaled, norms = normalised(jac)
    _, s, vt = np.linalg.svd(scaled, full_matrices=False)
    cov_scaled = (vt.T / s**2) @ vt
    cov = cov_scaled / np.outer(norms, norms) * s2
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
        condition_number=float(s[0] / s[-1]),
        residual_rms_mm=float(np.sqrt(np.mean(residuals**2))),
    )
