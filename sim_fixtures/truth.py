"""Judging parameters against a simulated arm's truth at points no seat used.

The truth of a fit is how its parameters measure where it was not fitted: noise-free poses of
the true arm with the probe at a point, computed with the identified parameters, spread about
their mean by the parameter error alone (F, as a seat's is judged), and the distance between two
such points' mean tips differs from the true distance. :data:`JUDGE_POINTS_MM` are eight cone
points spread over reach, height and azimuth that none of
:data:`armcal.sim_fixtures.arm.SEAT_POINTS_MM` is, reachable by both shipped profiles with varied
wrists.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from armcal.calib.inverse import solve_arm_joints
from armcal.calib.kinematics import tip_points_by_axis
from armcal.calib.profile import ArmProfile
from armcal.calib.volumetric import (
    CLOUD_SPAN_DEG,
    REACH_MARGIN,
    WorkspacePoses,
    poses_for_points,
    spread_points,
    workspace_poses,
)
from armcal.sim_fixtures.arm import poses_at

#: Eight points no simulated seat uses (mm, base frame).
JUDGE_POINTS_MM = np.array(
    [
        (600.0, 100.0, 300.0),
        (350.0, -250.0, 450.0),
        (-300.0, 400.0, 0.0),
        (550.0, -300.0, -200.0),
        (700.0, -100.0, 50.0),
        (-450.0, -200.0, 250.0),
        (200.0, 500.0, 350.0),
        (150.0, -550.0, 50.0),
    ]
)


@dataclass(frozen=True)
class PointErrors:
    """Parameter-induced errors at points (um): per point the rms deviation of the tips from
    their mean and F (mean E + 3 std E); per pair of points (``bars``) the length error."""

    rms_um: np.ndarray
    f_um: np.ndarray
    bars: np.ndarray
    length_error_um: np.ndarray

    @property
    def median_f_um(self) -> float:
        return float(np.median(self.f_um))

    @property
    def worst_length_um(self) -> float:
        return float(np.abs(self.length_error_um).max())

    def to_dict(self) -> dict:
        return {
            "median_f_um": self.median_f_um,
            "worst_length_um": self.worst_length_um,
            "rms_um": self.rms_um.tolist(),
            "f_um": self.f_um.tolist(),
            "length_error_um": self.length_error_um.tolist(),
        }


def true_poses(
    truth: np.ndarray, points_mm: np.ndarray, per_point: int = 12, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free readings (K, 6) deg of the true arm with its tip exactly on each point, the
    wrist drawn at random (seeded), and each pose's point index (K,)."""
    rng = np.random.default_rng(seed)
    readings = [
        poses_at(truth, p, per_point, rng, label=f"judge point {i}")
        for i, p in enumerate(points_mm)
    ]
    return np.concatenate(readings), np.repeat(np.arange(len(points_mm)), per_point)


def point_errors(
    params: np.ndarray, readings_deg: np.ndarray, point_index: np.ndarray, points_mm: np.ndarray
) -> PointErrors:
    """Errors of parameters ``params`` at true poses ``readings_deg`` whose tips truly are at
    ``points_mm[point_index]``."""
    tips = tip_points_by_axis(params, readings_deg)[0].T  # (K, 3)
    m = len(points_mm)
    onehot = point_index[:, None] == np.arange(m)
    count = onehot.sum(axis=0)
    centre = (onehot.T @ tips) / count[:, None]
    e = np.linalg.norm(tips - centre[point_index], axis=1)
    rms = np.sqrt((onehot.T @ e**2) / count)
    f = np.array([_f(e[onehot[:, i]]) for i in range(m)])
    bars = np.array(list(itertools.combinations(range(m), 2)))
    measured = np.linalg.norm(centre[bars[:, 1]] - centre[bars[:, 0]], axis=1)
    true = np.linalg.norm(points_mm[bars[:, 1]] - points_mm[bars[:, 0]], axis=1)
    return PointErrors(1000.0 * rms, 1000.0 * f, bars, 1000.0 * (measured - true))


def judge(
    truth: np.ndarray,
    params: np.ndarray,
    points_mm: np.ndarray = JUDGE_POINTS_MM,
    per_point: int = 12,
    seed: int = 0,
) -> PointErrors:
    """Errors of ``params`` against the true arm ``truth`` at ``points_mm`` (default the eight
    judge points), from ``per_point`` noise-free poses of the true arm at each."""
    readings, index = true_poses(truth, points_mm, per_point, seed)
    return point_errors(params, readings, index, points_mm)


def reach_poses(truth: np.ndarray, count: int = 12, seed: int = 0) -> WorkspacePoses:
    """Noise-free poses of the true arm at ``count`` points spread over its whole reach:
    farthest-point sampled from a seeded cloud of its tips (other points than the prediction's
    test points), each reached with the prediction's wrist grid."""
    rng = np.random.default_rng(seed)
    cloud = tip_points_by_axis(truth, rng.uniform(-1, 1, (4096, 6)) * CLOUD_SPAN_DEG)[0].T
    r = np.linalg.norm(cloud - cloud.mean(axis=0), axis=1)
    picks = spread_points(cloud[r <= REACH_MARGIN * r.max()], 3 * count)
    found = poses_for_points(truth, picks, rng)
    keep = np.isin(found.point_index, np.arange(count))
    return WorkspacePoses(
        found.points_mm[:count], found.readings_deg[keep], found.point_index[keep], found.joints
    )


def judge_at_test_points(profile: ArmProfile, truth: np.ndarray, params: np.ndarray) -> PointErrors:
    """Errors of ``params`` at the profile's test points
    (:func:`armcal.calib.volumetric.workspace_poses`), from noise-free poses of the true arm with
    the test poses' wrists (the few the true arm's solve misses are left out): what the accuracy
    prediction predicts, measured."""
    tp = workspace_poses(profile)
    readings = solve_arm_joints(truth, tp.points_mm[tp.point_index], tp.readings_deg, tp.joints)
    ok = ~np.isnan(readings).any(axis=1)
    return point_errors(params, readings[ok], tp.point_index[ok], tp.points_mm)


def _f(e: np.ndarray) -> float:
    return float(e.mean() + 3.0 * e.std(ddof=1))
