"""A representative subset of a capture, for the swarm: it only has to find the basin.

The swarm's cost grows with the poses (every iteration evaluates all of them for every chicken),
least squares' only linearly and it does the precise work, so the swarm runs on at most
:data:`SWARM_POSES_PER_SEAT` poses per seat and least squares and every figure on all of them.
The subset is chosen per seat (every seat keeps its share) by farthest-point sampling in joint
space: seeded first pose, then repeatedly the pose farthest from those chosen, distance measured
on the (cos, sin) of the six readings so that -179 and 179 degrees are neighbours. It keeps the
extremes of every joint's swing, which are what pins the parameters, rather than the crowd in
the middle a random draw would take.
"""

from __future__ import annotations

import numpy as np

from armcal.calib.posedata import PoseData

#: Most poses per seat the swarm sees.
SWARM_POSES_PER_SEAT = 200


def representative(data: PoseData, per_seat: int, seed: int) -> np.ndarray:
    """Sorted indices of at most ``per_seat`` poses of each seat of ``data`` (all of a seat
    with fewer), by farthest-point sampling in joint space from a seeded first pose."""
    rng = np.random.default_rng(seed)
    rad = np.deg2rad(data.readings_deg)
    features = np.concatenate([np.cos(rad), np.sin(rad)], axis=1)
    chosen = []
    for seat in range(len(data.seat_names)):
        idx = np.flatnonzero(data.seat_index == seat)
        if len(idx) <= per_seat:
            chosen.append(idx)
            continue
        f = features[idx]
        pick = [int(rng.integers(len(idx)))]
        nearest = _squared_distances(f, f[pick[0]])
        for _ in range(per_seat - 1):
            pick.append(int(np.argmax(nearest)))
            np.minimum(nearest, _squared_distances(f, f[pick[-1]]), out=nearest)
        chosen.append(idx[pick])
    return np.sort(np.concatenate(chosen))


def _squared_distances(f: np.ndarray, point: np.ndarray) -> np.ndarray:
    d = f - point
    return np.einsum("ij,ij->i", d, d)
