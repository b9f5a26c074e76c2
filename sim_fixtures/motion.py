"""An operator shaking the arm with its probe held in a cone: sensor readings as a function of time.

The operator moves the wrist (joints 4 to 6) from one random pose to the next over
``move_s`` seconds, the shoulder and elbow (joints 1 to 3) following so that the tip stays in
the seat, then holds still for ``hold_s`` seconds: the moment a capture is taken. The path is
tabulated at ``table_hz`` and interpolated; it repeats after the last keyframe.
:class:`MultiSeatMotion` is an operator who does this in several seats in turn, carrying the
probe from one seat to the next in between, and who follows instructions
(:meth:`MultiSeatMotion.instruct`): go to a seat, swing a joint further.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from armcal.calib.inverse import solve_arm_joints
from armcal.calib.profile import ArmProfile, load_profile
from armcal.sim_fixtures.arm import SEAT_POINTS_MM, seat_points, solve_readings, true_parameters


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
        sweep: tuple[int, float] | None = None,
        start_deg: np.ndarray | None = None,
    ) -> None:
        rng = np.random.default_rng(seed)
        self.params = np.asarray(params, dtype=float)
        self.seat_mm = np.asarray(seat_mm, dtype=float)
        self.move_s, self.hold_s = move_s, hold_s
        keys = self._keyframes(rng, keyframes, wrist_step_deg, sweep, start_deg)
        self._segments = []
        for a, b in _pairs(keys):
            self._segments.append(self._move(a, b, int(move_s * table_hz)))
            time.sleep(0)  # planned while the encoders run: let their thread answer its SYNC
        self._keys = keys
        self.period_s = len(keys) * (move_s + hold_s)

    def _keyframes(
        self,
        rng,
        count: int,
        step_deg: float,
        sweep: tuple[int, float] | None,
        start_deg: np.ndarray | None,
    ) -> np.ndarray:
        """Keyframes: a random walk of the wrist; with ``sweep = (joint index, range_deg)`` that
        joint zigzags through ``range_deg`` about where it starts (``start_deg``, else random)."""
        first = np.full((1, 6), np.nan)
        centre_deg = None
        if start_deg is not None:
            start = np.array(start_deg, dtype=float)
            if sweep is not None:  # begin one step along the sweep, not where the arm is
                centre_deg = start[sweep[0]]
                start[sweep[0]] += sweep[1] / 2.0 * ZIGZAG[1]
            first = solve_arm_joints(self.params, self.seat_mm[None], start[None])
        while np.isnan(first).any():
            first = solve_readings(self.params, self.seat_mm[None], rng)
        keys = [first[0]]
        if sweep is not None and centre_deg is None:
            centre_deg = first[0][sweep[0]]
        phase, tries = 2, 0
        while len(keys) < count and tries < 200 * count:
            tries += 1
            start = keys[-1].copy()
            start[3:] += rng.uniform(-step_deg, step_deg, 3)
            if sweep is not None:
                joint, span_deg = sweep
                wave = ZIGZAG[phase % len(ZIGZAG)] + rng.uniform(-0.1, 0.1)
                start[joint] = centre_deg + span_deg / 2.0 * wave
                if tries % 40 == 0:  # this step is out of reach: go on to the next
                    phase += 1
            start[4] = np.clip(start[4], -120.0, 120.0)
            r = solve_arm_joints(self.params, self.seat_mm[None], start[None])[0]
            if not np.isnan(r).any() and np.abs(r[:3] - keys[-1][:3]).max() < 60.0:
                keys.append(r)
                phase += 1
            time.sleep(0)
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


#: How far a resumed session moves the operator's seeds per pose already captured.
RESUME_SEED_STRIDE = 7919

#: A swept joint's path through its range, in halves of the range from where it starts.
ZIGZAG = (0.0, 0.5, 1.0, 0.5, 0.0, -0.5, -1.0, -0.5)


def _pairs(keys: np.ndarray):
    return zip(keys, np.roll(keys, -1, axis=0), strict=True)


def operator_motion(
    seed: int = 0, profile: ArmProfile | None = None, seat: str = "A"
) -> Callable[[float], np.ndarray]:
    """The motion of the seeded true arm of ``profile`` (default Table 1) in seat ``seat``."""
    profile = profile or load_profile()
    return OperatorMotion(true_parameters(profile, seed), np.array(SEAT_POINTS_MM[seat]), seed=seed)


class _Plan:
    """Where the operator goes from ``start_s``: the ``lead`` pieces once, then the ``loop``
    pieces over and over. A piece is ``(duration_s, path (n, 6), seat)``; n = 1 holds still."""

    def __init__(self, start_s: float, lead: list[_Piece], loop: list[_Piece]) -> None:
        self.start_s = start_s
        self._lead = lead
        self._loop = loop
        self._lead_starts = np.cumsum([0.0] + [d for d, _, _ in lead])
        self._loop_starts = np.cumsum([0.0] + [d for d, _, _ in loop])
        self.period_s = float(self._loop_starts[-1])

    def at(self, t_s: float) -> tuple[np.ndarray, str]:
        """The readings (deg) at ``t_s`` and the seat the operator is in or heading to."""
        u = max(t_s - self.start_s, 0.0)
        if u < self._lead_starts[-1]:
            pieces, starts = self._lead, self._lead_starts
        else:
            pieces, starts = self._loop, self._loop_starts
            u = (u - self._lead_starts[-1]) % self.period_s
        index = min(int(np.searchsorted(starts, u, side="right")) - 1, len(pieces) - 1)
        duration_s, path, seat = pieces[index]
        if len(path) == 1:
            return path[0].copy(), seat
        pos = (u - starts[index]) / duration_s * (len(path) - 1)
        i = min(int(pos), len(path) - 2)
        frac = pos - i
        return path[i] * (1.0 - frac) + path[i + 1] * frac, seat


_Piece = tuple[float, np.ndarray, str]


class MultiSeatMotion:
    """Callable ``motion(t_s) -> (6,)`` readings (deg) of an operator who visits seats in turn.

    In each seat the operator holds ``keyframes`` poses (``hold_s`` each, ``move_s`` between
    them, the tip staying in the cone), then lifts the probe and carries it to the next seat over
    ``transit_s``: a joint-space path with the shoulder raised by ``lift_deg`` midway, neither
    still nor in a cone. After the last seat the operator goes back to the first, so a run that
    rejected poses still finds fresh ones (the keyframes repeat, as duplicates).

    Told what to do (:meth:`instruct`), the operator does it from then on instead: goes to the
    seat named and shakes the arm there with fresh keyframes, or swings a joint through a
    range in the current seat, until told otherwise.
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
        self.params = np.asarray(params, dtype=float)
        self.seats_mm = {name: np.asarray(p, dtype=float) for name, p in seats_mm.items()}
        self.seats = tuple(seats_mm)
        self._keyframes = keyframes
        self._move_s, self._hold_s, self._table_hz = move_s, hold_s, table_hz
        self._transit_s, self._lift_deg = transit_s, lift_deg
        self._seed = seed + len(self.seats)  # the next fresh operator's seed
        operators = [
            self._operator(seat_mm, seed + i) for i, seat_mm in enumerate(seats_mm.values())
        ]
        loop: list[_Piece] = []
        for (name, here), there in zip(
            zip(self.seats, operators, strict=True), operators[1:] + operators[:1], strict=True
        ):
            loop += self._in_seat(here, name)[:-1]
            transit = _transit(here._keys[-1], there._keys[0], self._samples(transit_s), lift_deg)
            next_name = self.seats[(self.seats.index(name) + 1) % len(self.seats)]
            loop.append((transit_s, transit, next_name))
        self._plan = _Plan(0.0, [], loop)
        self._last_t_s = 0.0
        self._lock = threading.Lock()
        self.period_s = self._plan.period_s

    def __call__(self, t_s: float) -> np.ndarray:
        self._last_t_s = t_s
        return self._plan.at(t_s)[0]

    @property
    def seat(self) -> str:
        """The seat the operator is in (or carrying the probe to)."""
        return self._plan.at(self._last_t_s)[1]

    def instruct(self, instruction: Mapping[str, object]) -> None:
        """Follow an instruction from the capture's prompts, starting now:

        - ``{"op": "seat", "seat": "B"}``: carry the probe to seat B (nothing if it is there or
          on its way) and shake the arm there with fresh keyframes;
        - ``{"op": "swing", "joint": 4, "range_deg": 180}``: in the current seat, swing joint 4
          (1-based) through 180 deg about where it is, the rest of the wrist still wandering;
        - ``{"op": "vary"}``: new poses in the current seat (the last ones were duplicates);
        - ``"resumed": n`` in any of them: the capture continues a session of ``n`` poses, so
          the keyframes from now on are fresh ones (a seat instruction then shakes the arm
          with new keyframes even in the seat it is in).

        Other instructions, and seats this operator does not know, are ignored: a person would
        not know what to do with them either. Planning takes a few tenths of a second, on the
        caller's thread; the motion goes on meanwhile.
        """
        op = instruction.get("op")
        seat = self.seat
        resumed = instruction.get("resumed")
        if isinstance(resumed, int) and not isinstance(resumed, bool) and resumed > 0:
            # a session resumed with that many poses: new keyframes from here on, not the
            # ones this seed gave the runs before (they would all be duplicates)
            self._seed += RESUME_SEED_STRIDE * resumed
        if op == "seat":
            target = str(instruction.get("seat"))
            if target not in self.seats_mm or (target == seat and resumed is None):
                return
            operator = self._operator(self.seats_mm[target], self._next_seed())
            self._switch(operator, target, self._transit_s, self._lift_deg)
        elif op == "swing":
            joint = int(str(instruction.get("joint")))
            range_deg = float(str(instruction.get("range_deg")))
            if not 1 <= joint <= 6 or not range_deg > 0:
                return
            operator = self._operator(
                self.seats_mm[seat],
                self._next_seed(),
                sweep=(joint - 1, range_deg),
                start_deg=self._plan.at(self._last_t_s)[0],
            )
            self._switch(operator, seat, 2.0 * self._move_s, 0.0)
        elif op == "vary":
            operator = self._operator(self.seats_mm[seat], self._next_seed())
            self._switch(operator, seat, 2.0 * self._move_s, 0.0)

    def _switch(self, operator: OperatorMotion, seat: str, lead_s: float, lift_deg: float) -> None:
        """From now: a path from where the arm is to the operator's first keyframe, then its
        keyframes over and over."""
        with self._lock:
            t0 = self._last_t_s
            here = self._plan.at(t0)[0]
            path = _transit(here, operator._keys[0], self._samples(lead_s), lift_deg)
            self._plan = _Plan(t0, [(lead_s, path, seat)], self._in_seat(operator, seat))

    def _operator(self, seat_mm: np.ndarray, seed: int, **kwargs) -> OperatorMotion:
        return OperatorMotion(
            self.params,
            seat_mm,
            seed=seed,
            keyframes=self._keyframes,
            move_s=self._move_s,
            hold_s=self._hold_s,
            table_hz=self._table_hz,
            **kwargs,
        )

    def _in_seat(self, operator: OperatorMotion, seat: str) -> list[_Piece]:
        """Hold each keyframe, move to the next; the last move goes back to the first."""
        pieces: list[_Piece] = []
        for key, segment in zip(operator._keys, operator._segments, strict=True):
            pieces += [(self._hold_s, key[None], seat), (self._move_s, segment, seat)]
        return pieces

    def _next_seed(self) -> int:
        self._seed += 1
        return self._seed

    def _samples(self, duration_s: float) -> int:
        return int(duration_s * self._table_hz)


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
    :func:`armcal.sim_fixtures.arm.seat_points`, so a bar length given is true), and its
    parameters."""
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
