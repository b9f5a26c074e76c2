"""An operator shaking the arm with its probe held in a cone: sensor readings as a function of time.

The operator moves the wrist (joints 4 to 6) from one random pose to the next over
``move_s`` seconds, the shoulder and elbow (joints 1 to 3) following so that the tip stays in
the seat, then holds still for ``hold_s`` seconds: the moment a capture is taken. The path is
tabulated at ``table_hz`` and interpolated; it repeats after the last keyframe.
:class:`MultiSeatMotion` is an operator who does this in several seats in turn, carrying the
probe from one seat to the next in between.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from calib.inverse import solve_arm_joints
from calib.profile import ArmProfile, load_profile
from sim_fixtures.arm import SEAT_POINTS_MM, seat_points, solve_readings, true_parameters


class OperatorMotion:
    """Callable ``motion(t_s) -> (6,)`` sensor readings in degrees of a probe held in a seat."""

    def __init__(
        self,
        params: np.ndarray,
        seat_mm: np.ndarray,
        *,
        seed: int = 0,
        keyframes: int = 24,
        move_s: float = 2.0,
        hold_s: float = 1.0,
        table_hz: float = 100.0,
        wrist_step_deg: float = 35.0,
    ) -> None:
        rng = np.random.default_rng(seed)
        self.params = np.asarray(params, dtype=float)
        self.seat_mm = np.asarray(seat_mm, dtype=float)
        self.move_s, self.hold_s = move_s, hold_s
        keys = self._keyframes(rng, keyframes, wrist_step_deg)
        self._segments = [self._move(a, b, int(move_s * table_hz)) for a, b in _pairs(keys)]
        self._keys = keys
        self.period_s = len(keys) * (move_s + hold_s)

    def _keyframes(self, rng, count: int, step_deg: float) -> np.ndarray:
        first = solve_readings(self.params, self.seat_mm[None], rng)
        while np.isnan(first).any():
            first = solve_readings(self.params, self.seat_mm[None], rng)
        keys = [first[0]]
        while len(keys) < count:
            start = keys[-1].copy()
            start[3:] += rng.uniform(-step_deg, step_deg, 3)
            start[4] = np.clip(start[4], -120.0, 120.0)
            r = solve_arm_joints(self.params, self.seat_mm[None], start[None])[0]
            if not np.isnan(r).any() and np.abs(r[:3] - keys[-1][:3]).max() < 60.0:
                keys.append(r)
        return np.array(keys)

    def _move(self, a: np.ndarray, b: np.ndarray, samples: int) -> np.ndarray:
        s = np.linspace(0.0, 1.0, samples + 1)
        s = s * s * (3.0 - 2.0 * s)  # smoothstep: the operator starts and stops gently
        start = a + (b - a) * s[:, None]
        path = solve_arm_joints(self.params, np.repeat(self.seat_mm[None], len(s), 0), start)
        bad = np.isnan(path).any(axis=1)
        path[bad] = start[bad]  # a sample the solver missed: rare, and it is not a still pose
        return path

    def __call__(self, t_s: float) -> np.ndarray:
        t = t_s % self.period_s
        index, within = divmod(t, self.move_s + self.hold_s)
        index = int(index)
        if within < self.hold_s:
            return self._keys[index].copy()
        path = self._segments[index]
        pos = (within - self.hold_s) / self.move_s * (len(path) - 1)
        i = min(int(pos), len(path) - 2)
        frac = pos - i
        return path[i] * (1.0 - frac) + path[i + 1] * frac


def _pairs(keys: np.ndarray):
    return zip(keys, np.roll(keys, -1, axis=0), strict=True)


def operator_motion(
    seed: int = 0, profile: ArmProfile | None = None, seat: str = "A"
) -> Callable[[float], np.ndarray]:
    """The motion of the seeded true arm of ``profile`` (default Table 1) in seat ``seat``."""
    profile = profile or load_profile()
    return OperatorMotion(true_parameters(profile, seed), np.array(SEAT_POINTS_MM[seat]), seed=seed)


class MultiSeatMotion:
    """Callable ``motion(t_s) -> (6,)`` readings (deg) of an operator who visits seats in turn.

    In each seat the operator holds ``keyframes`` poses (``hold_s`` each, ``move_s`` between
    them, the tip staying in the cone), then lifts the probe and carries it to the next seat over
    ``transit_s``: a joint-space path with the shoulder raised by ``lift_deg`` midway, neither
    still nor in a cone. After the last seat the operator goes back to the first, so a run that
    rejected poses still finds fresh ones (the keyframes repeat, as duplicates).
    """

    def __init__(
        self,
        params: np.ndarray,
        seats_mm: Mapping[str, np.ndarray],
        *,
        seed: int = 0,
        keyframes: int = 24,
        move_s: float = 2.0,
        hold_s: float = 1.0,
        transit_s: float = 3.0,
        lift_deg: float = 20.0,
        table_hz: float = 100.0,
    ) -> None:
        operators = [
            OperatorMotion(
                params,
                seat_mm,
                seed=seed + i,
                keyframes=keyframes,
                move_s=move_s,
                hold_s=hold_s,
                table_hz=table_hz,
            )
            for i, seat_mm in enumerate(seats_mm.values())
        ]
        self.seats = tuple(seats_mm)
        pieces: list[tuple[float, np.ndarray]] = []  # (duration_s, path (n, 6)); n = 1 holds
        for here, there in zip(operators, operators[1:] + operators[:1], strict=True):
            for k, key in enumerate(here._keys):
                pieces.append((hold_s, key[None]))
                if k < len(here._keys) - 1:
                    pieces.append((move_s, here._segments[k]))
            transit = _transit(here._keys[-1], there._keys[0], int(transit_s * table_hz), lift_deg)
            pieces.append((transit_s, transit))
        self._starts_s = np.cumsum([0.0] + [d for d, _ in pieces])
        self._pieces = pieces
        self.period_s = float(self._starts_s[-1])

    def __call__(self, t_s: float) -> np.ndarray:
        t = t_s % self.period_s
        index = min(
            int(np.searchsorted(self._starts_s, t, side="right")) - 1, len(self._pieces) - 1
        )
        duration_s, path = self._pieces[index]
        if len(path) == 1:
            return path[0].copy()
        pos = (t - self._starts_s[index]) / duration_s * (len(path) - 1)
        i = min(int(pos), len(path) - 2)
        frac = pos - i
        return path[i] * (1.0 - frac) + path[i + 1] * frac


def _transit(a: np.ndarray, b: np.ndarray, samples: int, lift_deg: float) -> np.ndarray:
    """Joint-space path from ``a`` to ``b`` (smoothstep) with the shoulder raised midway."""
    s = np.linspace(0.0, 1.0, max(samples, 2) + 1)
    smooth = s * s * (3.0 - 2.0 * s)
    path = a + (b - a) * smooth[:, None]
    path[:, 1] -= lift_deg * np.sin(np.pi * s)
    return path


def multi_seat_motion(
    seats: Sequence[str],
    *,
    seed: int = 0,
    profile: ArmProfile | None = None,
    lengths_mm: Mapping[tuple[str, str], float] | None = None,
    keyframes: int = 24,
    move_s: float = 2.0,
    hold_s: float = 1.0,
    transit_s: float = 3.0,
) -> tuple[MultiSeatMotion, np.ndarray]:
    """The seeded true arm of ``profile`` visiting ``seats`` (placed by
    :func:`sim_fixtures.arm.seat_points`, so a bar length given is true), and its parameters."""
    profile = profile or load_profile()
    truth = true_parameters(profile, seed)
    points = seat_points(list(seats), dict(lengths_mm or {}))
    motion = MultiSeatMotion(
        truth,
        points,
        seed=seed,
        keyframes=keyframes,
        move_s=move_s,
        hold_s=hold_s,
        transit_s=transit_s,
    )
    return motion, truth
