"""An operator shaking the arm with its probe held in a cone: sensor readings as a function of time.

The operator moves the wrist (joints 4 to 6) from one random pose to the next over
``move_s`` seconds, the shoulder and elbow (joints 1 to 3) following so that the tip stays in
the seat, then holds still for ``hold_s`` seconds: the moment a capture is taken. The path is
tabulated at ``table_hz`` and interpolated; it repeats after the last keyframe.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from calib.profile import ArmProfile, load_profile
from sim_fixtures.arm import SEAT_POINTS_MM, solve_arm_joints, solve_readings, true_parameters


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
