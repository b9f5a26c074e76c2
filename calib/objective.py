"""The single-point objective: how far the computed tips of one seat spread about their mean.

For each pose k, ``E_k = |p_k - mean(p)|`` (paper eqs 5 and 6) where the mean is over the poses
of the same cone seat, since with several seats each has its own unknown point. The objective is
``F = mean(E) + 3 std(E)`` over all poses, with the sample std (N - 1) (eqs 7 to 9). Everything
is batched over P parameter sets: one call evaluates a whole swarm.
"""

from __future__ import annotations

import numpy as np

from armcal.calib.jitcache import njit
from armcal.calib.kinematics import _tips_one, as_param_batch, tip_points_by_axis
from armcal.calib.posedata import PoseData


@njit(cache=True, fastmath=True)
def _objective_batch(params, cs, ss, offsets, out, out_means):
    """F of each parameter set into out (P,), seat means into out_means (P, C, 3); poses
    sorted by seat, seat c at offsets[c]:offsets[c + 1]."""
    n = cs.shape[1]
    tips = np.empty((3, n))
    e = np.empty(n)
    for p in range(params.shape[0]):
        _tips_one(params[p], cs, ss, tips)
        total = 0.0
        for c in range(offsets.shape[0] - 1):
            lo = offsets[c]
            hi = offsets[c + 1]
            mx = 0.0
            my = 0.0
            mz = 0.0
            for k in range(lo, hi):
                mx += tips[0, k]
                my += tips[1, k]
                mz += tips[2, k]
            mx /= hi - lo
            my /= hi - lo
            mz /= hi - lo
            out_means[p, c, 0] = mx
            out_means[p, c, 1] = my
            out_means[p, c, 2] = mz
            for k in range(lo, hi):
                dx = tips[0, k] - mx
                dy = tips[1, k] - my
                dz = tips[2, k] - mz
                e[k] = np.sqrt(dx * dx + dy * dy + dz * dz)
                total += e[k]
        mean_e = total / n
        var = 0.0
        for k in range(n):
            var += (e[k] - mean_e) ** 2
        out[p] = mean_e + 3.0 * np.sqrt(var / (n - 1))


def objective(params: np.ndarray, data: PoseData) -> np.ndarray:
    """F = mean(E) + 3 std(E) in mm for each of P parameter sets (P, 27); returns (P,).

    A (27,) vector gives a (1,) result. Needs at least two poses.
    """
    return objective_and_means(params, data)[0]


def objective_and_means(params: np.ndarray, data: PoseData) -> tuple[np.ndarray, np.ndarray]:
    """F (P,) in mm and each seat's mean tip (P, n_cones, 3) in mm, from one kernel pass."""
    if len(data) < 2:
        raise ValueError("the objective needs at least two poses")
    x = as_param_batch(params)
    out = np.empty(x.shape[0])
    means = np.empty((x.shape[0], len(data.seat_names), 3))
    pose_set, offsets = data.grouped
    _objective_batch(x, pose_set.cos, pose_set.sin, offsets, out, means)
    return out, means


def deviations(params: np.ndarray, data: PoseData) -> np.ndarray:
    """Tip minus its seat's mean tip, ``p_k - mean(p)`` in mm, shape (P, N, 3)."""
    tips = tip_points_by_axis(params, data.pose_set)  # (P, 3, N)
    means = _seat_means(tips, data)
    return (tips - means[:, :, data.seat_index]).transpose(0, 2, 1)


def seat_means(params: np.ndarray, data: PoseData) -> np.ndarray:
    """Mean tip point of each seat in mm, shape (P, n_cones, 3), in order of ``seat_names``."""
    return _seat_means(tip_points_by_axis(params, data.pose_set), data).transpose(0, 2, 1)


def _seat_means(tips: np.ndarray, data: PoseData) -> np.ndarray:
    """(P, 3, n_cones) means of axis-major tips (P, 3, N) over each seat's poses."""
    onehot = data.seat_index[:, None] == np.arange(len(data.seat_names))  # (N, C)
    return (tips @ onehot) / onehot.sum(axis=0)
