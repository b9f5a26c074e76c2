"""Batched MDH forward kinematics: a whole swarm of parameter sets by a whole pose set per call.

Each link is Craig's modified DH transform ``T(i-1,i) = Rx(alpha_{i-1}) Dx(a_{i-1}) Rz(theta_i)
Dz(d_i)`` with ``theta_i = theta0_i + sensor reading_i`` (paper eqs 1 to 3; the matrix printed as
eq 1 has sign errors, the product of the four elementary transforms is the definition). The tip is
``T01 T12 ... T56 [lx, ly, lz, 1]``.

Why a compiled loop: a swarm iteration evaluates P x N tips (100 x 100 and more) thousands of
times. The kernel applies the six transforms to the probe point from the last link backwards, so
no 4x4 matrix is ever formed, and reuses the sensor angles' cos/sin (computed once per pose set)
through the angle-sum identity, so the inner loop over poses is multiply-adds that LLVM
vectorises. See ``bench/kinematics.py`` for the figures.
"""

from __future__ import annotations

import numpy as np

from armcal.calib.jitcache import njit
from armcal.calib.parameters import N_PARAMS


class PoseSet:
    """Sensor readings (N, 6) in degrees with their cos/sin precomputed once, joint-major."""

    def __init__(self, readings_deg: np.ndarray) -> None:
        readings = np.asarray(readings_deg, dtype=float)
        if readings.ndim != 2 or readings.shape[1] != 6:
            raise ValueError(f"sensor readings must have shape (N, 6), got {readings.shape}")
        self.readings_deg = readings
        rad = np.deg2rad(readings.T)
        self.cos = np.ascontiguousarray(np.cos(rad))
        self.sin = np.ascontiguousarray(np.sin(rad))

    def __len__(self) -> int:
        return self.readings_deg.shape[0]


def as_pose_set(poses: PoseSet | np.ndarray) -> PoseSet:
    return poses if isinstance(poses, PoseSet) else PoseSet(poses)


def as_param_batch(params: np.ndarray) -> np.ndarray:
    """(P, 27) float array from a (27,) or (P, 27) input."""
    x = np.asarray(params, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != N_PARAMS:
        raise ValueError(f"parameters must have shape (27,) or (P, 27), got {np.shape(params)}")
    return np.ascontiguousarray(x)


@njit(cache=True, fastmath=True)
def _tips_one(x, cs, ss, out):
    """Tips of one parameter set x (27,) for all poses into out (3, N)."""
    n = cs.shape[1]
    ox = out[0]
    oy = out[1]
    oz = out[2]
    lx = x[24]
    ly = x[25]
    lz = x[26]
    for k in range(n):
        ox[k] = lx
        oy[k] = ly
        oz[k] = lz
    for j in range(5, -1, -1):
        a = x[j]
        alpha = np.deg2rad(x[6 + j])
        ca = np.cos(alpha)
        sa = np.sin(alpha)
        d = x[12 + j]
        t0 = np.deg2rad(x[18 + j])
        c0 = np.cos(t0)
        s0 = np.sin(t0)
        csj = cs[j]
        ssj = ss[j]
        for k in range(n):
            c = c0 * csj[k] - s0 * ssj[k]
            s = s0 * csj[k] + c0 * ssj[k]
            px = ox[k]
            py = oy[k]
            pz = oz[k] + d
            qx = c * px - s * py + a
            qy = s * px + c * py
            ox[k] = qx
            oy[k] = ca * qy - sa * pz
            oz[k] = sa * qy + ca * pz


@njit(cache=True)
def _tips_batch(params, cs, ss, out):
    for p in range(params.shape[0]):
        _tips_one(params[p], cs, ss, out[p])


def tip_points(params: np.ndarray, poses: PoseSet | np.ndarray) -> np.ndarray:
    """Tip points in mm, shape (P, N, 3), of P parameter sets (P, 27) at N poses.

    ``poses`` is a :class:`PoseSet` or sensor readings (N, 6) in degrees. A (27,) parameter
    vector is treated as P = 1. The result is a view of a (P, 3, N) array.
    """
    return tip_points_by_axis(params, poses).transpose(0, 2, 1)


def tip_points_by_axis(params: np.ndarray, poses: PoseSet | np.ndarray) -> np.ndarray:
    """Tip points in mm with axis-major layout (P, 3, N): the kernel's own, no copy."""
    x = as_param_batch(params)
    pose_set = as_pose_set(poses)
    out = np.empty((x.shape[0], 3, len(pose_set)))
    _tips_batch(x, pose_set.cos, pose_set.sin, out)
    return out
