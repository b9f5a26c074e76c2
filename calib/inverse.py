"""Inverse kinematics for the tip position: readings of an arm that put its probe on given points.

Only the tip position is constrained (3 equations), so three joints that position the tip are
solved and the other three keep the values they start with: the start decides the wrist
orientation. The simulator uses this to seat its probe; the accuracy prediction
(:mod:`armcal.calib.volumetric`) to find poses of the identified arm reaching its test points.
"""

from __future__ import annotations

import numpy as np

from armcal.calib.kinematics import tip_points

#: Joints that place the tip, tried in turn: shoulder and elbow are joints 2 and 3 on an arm
#: with parallel joints (Table 1), joints 2 and 4 on a 2-2-2 arm whose joint 3 is a roll.
POSITION_JOINTS = ((0, 1, 2), (0, 1, 3))

#: A solved tip within this of its target (mm) counts as reaching it.
REACHED_MM = 1e-9


def solve_arm_joints(
    params: np.ndarray,
    targets_mm: np.ndarray,
    start_deg: np.ndarray,
    joints: tuple[int, int, int] = POSITION_JOINTS[0],
    iterations: int = 60,
    stop_mm: float = 0.0,
) -> np.ndarray:
    """Readings as ``start_deg`` (M, 6) but with ``joints`` solved, from there, by damped Newton
    so that the tip reaches ``targets_mm`` (M, 3); rows that failed are NaN. The iterations end
    early once every row is within ``stop_mm`` (0: never, the same steps however fast)."""
    m = len(targets_mm)
    r = np.array(start_deg, dtype=float)
    cols = list(joints)
    step_deg = 1e-6
    for _ in range(iterations):
        probes = np.concatenate([r] + [r + step_deg * np.eye(6)[j] for j in cols])
        tips = tip_points(params, probes)[0].reshape(4, m, 3)
        residual = tips[0] - targets_mm
        if np.abs(residual).max() < stop_mm:
            break
        jac = np.stack([(tips[j + 1] - tips[0]) / step_deg for j in range(3)], axis=2)
        ok = np.abs(np.linalg.det(jac)) > 1e-9
        delta = np.zeros((m, 3))
        delta[ok] = -np.linalg.solve(jac[ok], residual[ok][:, :, None])[:, :, 0]
        longest = np.abs(delta).max(axis=1, keepdims=True)
        delta *= np.minimum(1.0, 10.0 / np.maximum(longest, 1e-300))
        r[:, cols] += delta
    residual = tip_points(params, r)[0] - targets_mm
    r[np.linalg.norm(residual, axis=1) > REACHED_MM] = np.nan
    return r


def reach(
    params: np.ndarray,
    targets_mm: np.ndarray,
    start_deg: np.ndarray,
    iterations: int = 60,
    stop_mm: float = 0.0,
) -> np.ndarray:
    """Readings (M, 6) that put the tip of arm ``params`` on ``targets_mm`` (M, 3) from
    ``start_deg`` (M, 6), trying the :data:`POSITION_JOINTS` in turn (the next only while half the
    rows or more failed, kept if it reaches more). Rows that did not converge are NaN.
    ``stop_mm``: as :func:`solve_arm_joints`'s."""
    best = solve_arm_joints(params, targets_mm, start_deg, POSITION_JOINTS[0], iterations, stop_mm)
    for joints in POSITION_JOINTS[1:]:
        if np.isnan(best).any(axis=1).mean() < 0.5:
            break
        r = solve_arm_joints(params, targets_mm, start_deg, joints, iterations, stop_mm)
        if np.isnan(r).any(axis=1).sum() < np.isnan(best).any(axis=1).sum():
            best = r
    return best
