"""A simulated arm whose true parameters are known, and poses of its probe seated in cones.

The true arm is a profile's nominal plus seeded deviations. Poses are found by solving the tip
constraint ``tip(readings) = cone point + seating noise`` for joints 1 to 3 from random starts,
with joints 4 to 6 drawn at random, so the poses spread over the joint space. The readings are
then what the encoders report: quantised to counts per revolution, plus Gaussian noise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from armcal.base.errors import ConfigError
from armcal.calib.inverse import reach
from armcal.calib.parameters import IS_ANGLE
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.drivers.base import wrap_deg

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


def seat_points(seats: list[str], lengths_mm: dict[tuple[str, str], float]) -> dict:
    """Seat positions (mm): the standard points, except that each bar's second seat is moved to
    satisfy its bars. A seat may end several bars (``A-B`` and ``C-B``: the bar moved to a
    second placement) and a placed seat may anchor the next (``A-B``, ``B-C``).

    A seat ending one bar moves along the bar toward its standard point; one ending several goes
    to the point at all its lengths nearest its anchors' mean reach and height (where the anchors
    are, the arm reaches with varied wrists).

    Raises:
        ConfigError: an unknown seat, bars that close a loop, or lengths no point satisfies.
    """
    known = SEAT_POINTS_MM | VERIFICATION_POINTS_MM
    points = {}
    for name in seats:
        if name not in known:
            raise ConfigError(f"no simulated seat {name!r}; available: {', '.join(known)}")
        points[name] = np.array(known[name])
    for first, second in lengths_mm:
        if first not in points or second not in points:
            raise ConfigError(f"length {first}-{second} names a seat not simulated")
    bars_to: dict[str, list[tuple[str, float]]] = {}
    for (first, second), length in lengths_mm.items():
        bars_to.setdefault(second, []).append((first, length))
    placed = set(points) - set(bars_to)
    while bars_to:
        ready = [s for s, bars in bars_to.items() if all(a in placed for a, _ in bars)]
        if not ready:
            raise ConfigError(
                f"the bars close a loop through seat(s) {', '.join(sorted(bars_to))}: name each "
                "seat as the second end (the one placed) of bars to seats already placed"
            )
        for seat in ready:
            anchors = bars_to.pop(seat)
            found = _place(
                points[seat],
                np.array([points[a] for a, _ in anchors]),
                np.array([d for _, d in anchors]),
            )
            if found is None:
                bars = ", ".join(f"{a}-{seat}={d:g} mm" for a, d in anchors)
                raise ConfigError(f"cannot place seat {seat}: no point satisfies {bars}")
            points[seat] = found
            placed.add(seat)
    return points


def _place(
    standard_mm: np.ndarray, anchors_mm: np.ndarray, lengths_mm: np.ndarray
) -> np.ndarray | None:
    """A point at ``lengths_mm`` from each of ``anchors_mm`` (see :func:`seat_points`)."""
    if len(anchors_mm) == 1:
        direction = standard_mm - anchors_mm[0]
        return anchors_mm[0] + direction / np.linalg.norm(direction) * lengths_mm[0]
    reach_mm = np.hypot(anchors_mm[:, 0], anchors_mm[:, 1]).mean()
    height_mm = anchors_mm[:, 2].mean()
    turn = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    starts = np.stack([reach_mm * np.cos(turn), reach_mm * np.sin(turn), np.full(72, height_mm)])
    found = _at_distances(starts.T, anchors_mm, lengths_mm)
    if not len(found):
        return None
    off = np.hypot(np.hypot(found[:, 0], found[:, 1]) - reach_mm, found[:, 2] - height_mm)
    return found[np.argmin(off)]


def _at_distances(
    starts_mm: np.ndarray, anchors_mm: np.ndarray, lengths_mm: np.ndarray
) -> np.ndarray:
    """Points (from each start, by Gauss-Newton with minimum-norm steps) at ``lengths_mm`` from
    each of ``anchors_mm``; the starts that do not converge are left out."""
    p = np.array(starts_mm, dtype=float)  # (S, 3)
    for _ in range(50):
        diff = p[:, None, :] - anchors_mm[None]  # (S, k, 3)
        dist = np.linalg.norm(diff, axis=2)
        jac = diff / dist[:, :, None]
        p = p - np.einsum("sdk,sk->sd", np.linalg.pinv(jac), dist - lengths_mm)
    miss = np.abs(np.linalg.norm(p[:, None, :] - anchors_mm[None], axis=2) - lengths_mm)
    return p[miss.max(axis=1) < 1e-9]


def solve_readings(
    params: np.ndarray, targets_mm: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Sensor readings (degrees) that put the tip of arm ``params`` on each target (M, 3).

    Three joints that position the tip are solved (:func:`armcal.calib.inverse.reach`) from random
    starts, the other three are random. Rows that did not converge are NaN.
    """
    start = rng.uniform(-1.0, 1.0, (len(targets_mm), 6)) * READING_SPAN_DEG
    return reach(params, targets_mm, start)


def poses_at(
    params: np.ndarray,
    point_mm: np.ndarray,
    count: int,
    rng: np.random.Generator,
    seating_mm: float = 0.0,
    label: str = "",
) -> np.ndarray:
    """``count`` readings (deg) of arm ``params`` with the tip on ``point_mm`` (plus Gaussian
    seating scatter, 1 sigma per axis), the wrist drawn at random.

    Raises:
        ConfigError: the point cannot be reached often enough (``label`` names it).
    """
    found = np.empty((0, 6))
    for _ in range(20):
        need = count - len(found)
        if need <= 0:
            break
        targets = point_mm + rng.normal(0.0, seating_mm, (3 * need + 8, 3))
        r = solve_readings(params, targets, rng)
        found = np.concatenate([found, r[~np.isnan(r).any(axis=1)]])
    if len(found) < count:
        raise ConfigError(f"could not place {count} poses in seat {label or point_mm}")
    return found[:count]


def simulate_capture(
    profile: ArmProfile,
    *,
    seats: list[str],
    n_per_seat: int,
    seed: int,
    lengths_mm: dict[tuple[str, str], float] | None = None,
    noise: Noise = Noise(),
    truth: np.ndarray | None = None,
    progress: Callable[[str], None] | None = None,
) -> SimulatedCapture:
    """Simulate ``n_per_cone`` poses in each seat of the true arm (``truth``, or seeded);
    ``progress(seat)`` is called as each seat's poses are done (a long job shows it goes on).

    Raises:
        ConfigError: unknown seat, bad count, or poses that cannot be solved.
    """
    if n_per_seat < 2:
        raise ConfigError("need at least 2 poses per seat")
    lengths_mm = dict(lengths_mm or {})
    x = true_parameters(profile, seed) if truth is None else np.asarray(truth, dtype=float)
    points = seat_points(seats, lengths_mm)
    rng = np.random.default_rng(seed + 1)
    readings, labels = [], []
    for name in seats:
        readings.append(poses_at(x, points[name], n_per_seat, rng, noise.seating_mm, name))
        labels += [name] * n_per_seat
        if progress is not None:
            progress(name)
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
