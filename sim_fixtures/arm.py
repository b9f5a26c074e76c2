"""A simulated arm whose true parameters are known, and poses of its probe seated in cones.

The true arm is a profile's nominal plus seeded deviations. Poses are found by solving the tip
constraint ``tip(readings) = cone point + seating noise`` for joints 1 to 3 from random starts,
with joints 4 to 6 drawn at random, so the poses spread over the joint space. The readings are
then what the encoders report: quantised to counts per revolution, plus Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armcal.errors import ConfigError
from calib.kinematics import tip_points
from calib.parameters import IS_ANGLE
from calib.posedata import PoseData
from calib.profile import ArmProfile
from drivers.base import wrap_deg

#: Where the seats go, in the base frame (mm): mid-reach points that most wrist poses can reach.
SEAT_POINTS_MM = {
    "A": (480.0, 0.0, 150.0),
    "B": (240.0, 415.0, 150.0),
    "C": (240.0, -415.0, 150.0),
    "D": (420.0, 200.0, -100.0),
}

#: Verification seats (``armcal verify --simulate``): other heights and reaches, none of them a
#: calibration seat's position, so a verification there is independent of the fit.
VERIFICATION_POINTS_MM = {
    "V1": (380.0, -230.0, 0.0),
    "V2": (560.0, 150.0, 60.0),
    "V3": (500.0, -250.0, 150.0),
}

#: Range each joint's reading is drawn from, degrees.
READING_SPAN_DEG = np.array([180.0, 150.0, 150.0, 180.0, 120.0, 180.0])


@dataclass(frozen=True)
class Noise:
    """Measurement imperfections of a simulated capture."""

    encoder_deg: float = 0.0005
    """Gaussian noise of each reading (1 sigma), degrees."""
    counts_per_rev: int = 2**20
    """Encoder resolution; readings are quantised to it (0 = no quantisation)."""
    seating_mm: float = 0.002
    """Gaussian scatter of the probe tip in the cone (1 sigma per axis), mm."""


NO_NOISE = Noise(encoder_deg=0.0, counts_per_rev=0, seating_mm=0.0)


@dataclass(frozen=True)
class SimulatedCapture:
    """Simulated data with its truth: parameters (27,), seat points (mm) and bar lengths (mm)."""

    data: PoseData
    truth: np.ndarray
    seat_points_mm: dict[str, np.ndarray]
    lengths_mm: dict[tuple[str, str], float]


def true_parameters(
    profile: ArmProfile, seed: int, length_dev_mm: float = 0.3, angle_dev_deg: float = 0.3
) -> np.ndarray:
    """Nominal plus Gaussian deviations (1 sigma given), folded back inside the profile bounds."""
    rng = np.random.default_rng(seed)
    scale = np.where(IS_ANGLE, angle_dev_deg, length_dev_mm)
    x = profile.nominal + rng.normal(0.0, 1.0, profile.nominal.shape) * scale
    x = np.where(x < profile.lower, 2 * profile.lower - x, x)
    x = np.where(x > profile.upper, 2 * profile.upper - x, x)
    return np.clip(x, profile.lower, profile.upper)


def seat_points(cones: list[str], lengths_mm: dict[tuple[str, str], float]) -> dict:
    """Seat positions: the standard points, except a bar's second seat, placed at its length."""
    known = SEAT_POINTS_MM | VERIFICATION_POINTS_MM
    points = {}
    for name in cones:
        if name not in known:
            raise ConfigError(f"no simulated seat {name!r}; available: {', '.join(known)}")
        points[name] = np.array(known[name])
    for (first, second), length in lengths_mm.items():
        if first not in points or second not in points:
            raise ConfigError(f"length {first}-{second} names a seat not simulated")
        direction = points[second] - points[first]
        points[second] = points[first] + direction / np.linalg.norm(direction) * length
    return points


#: Joints that place the tip, tried in turn: shoulder and elbow are joints 2 and 3 on an arm
#: with parallel joints (Table 1), joints 2 and 4 on a 2-2-2 arm whose joint 3 is a roll.
POSITION_JOINTS = ((0, 1, 2), (0, 1, 3))


def solve_readings(
    params: np.ndarray, targets_mm: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Sensor readings (degrees) that put the tip of arm ``params`` on each target (M, 3).

    Three joints that position the tip are solved from random starts, the other three are
    random. Rows that did not converge are NaN.
    """
    start = rng.uniform(-1.0, 1.0, (len(targets_mm), 6)) * READING_SPAN_DEG
    best = solve_arm_joints(params, targets_mm, start, POSITION_JOINTS[0])
    for joints in POSITION_JOINTS[1:]:
        if np.isnan(best).any(axis=1).mean() < 0.5:
            break
        r = solve_arm_joints(params, targets_mm, start, joints)
        if np.isnan(r).any(axis=1).sum() < np.isnan(best).any(axis=1).sum():
            best = r
    return best


def solve_arm_joints(
    params: np.ndarray,
    targets_mm: np.ndarray,
    start_deg: np.ndarray,
    joints: tuple[int, int, int] = POSITION_JOINTS[0],
    iterations: int = 60,
) -> np.ndarray:
    """Readings as ``start_deg`` (M, 6) but with ``joints`` solved, from there, by damped Newton
    so that the tip reaches ``targets_mm`` (M, 3); rows that failed are NaN."""
    m = len(targets_mm)
    r = np.array(start_deg, dtype=float)
    cols = list(joints)
    step_deg = 1e-6
    for _ in range(iterations):
        probes = np.concatenate([r] + [r + step_deg * np.eye(6)[j] for j in cols])
        tips = tip_points(params, probes)[0].reshape(4, m, 3)
        residual = tips[0] - targets_mm
        jac = np.stack([(tips[j + 1] - tips[0]) / step_deg for j in range(3)], axis=2)
        ok = np.abs(np.linalg.det(jac)) > 1e-9
        delta = np.zeros((m, 3))
        delta[ok] = -np.linalg.solve(jac[ok], residual[ok][:, :, None])[:, :, 0]
        longest = np.abs(delta).max(axis=1, keepdims=True)
        delta *= np.minimum(1.0, 10.0 / np.maximum(longest, 1e-300))
        r[:, cols] += delta
    residual = tip_points(params, r)[0] - targets_mm
    r[np.linalg.norm(residual, axis=1) > 1e-9] = np.nan
    return r


def simulate_capture(
    profile: ArmProfile,
    *,
    cones: list[str],
    n_per_cone: int,
    seed: int,
    lengths_mm: dict[tuple[str, str], float] | None = None,
    noise: Noise = Noise(),
    truth: np.ndarray | None = None,
) -> SimulatedCapture:
    """Simulate ``n_per_cone`` poses in each seat of the true arm (``truth``, or seeded).

    Raises:
        ConfigError: unknown seat, bad count, or poses that cannot be solved.
    """
    if n_per_cone < 2:
        raise ConfigError("need at least 2 poses per cone")
    lengths_mm = dict(lengths_mm or {})
    x = true_parameters(profile, seed) if truth is None else np.asarray(truth, dtype=float)
    points = seat_points(cones, lengths_mm)
    rng = np.random.default_rng(seed + 1)
    readings, labels = [], []
    for name in cones:
        found = np.empty((0, 6))
        for _ in range(20):
            need = n_per_cone - len(found)
            if need <= 0:
                break
            batch = 3 * need + 8
            targets = points[name] + rng.normal(0.0, noise.seating_mm, (batch, 3))
            r = solve_readings(x, targets, rng)
            found = np.concatenate([found, r[~np.isnan(r).any(axis=1)]])
        if len(found) < n_per_cone:
            raise ConfigError(f"could not place {n_per_cone} poses in seat {name}")
        readings.append(found[:n_per_cone])
        labels += [name] * n_per_cone
    sensor = _as_encoders_report(np.concatenate(readings), noise, rng)
    data = PoseData(sensor, np.array(labels))
    lengths = {(a, b): float(np.linalg.norm(points[b] - points[a])) for a, b in lengths_mm}
    return SimulatedCapture(data, x, points, lengths)


def _as_encoders_report(readings: np.ndarray, noise: Noise, rng: np.random.Generator):
    out = readings + rng.normal(0.0, noise.encoder_deg, readings.shape)
    if noise.counts_per_rev:
        count_deg = 360.0 / noise.counts_per_rev
        out = np.round(out / count_deg) * count_deg
    return wrap_deg(out)
