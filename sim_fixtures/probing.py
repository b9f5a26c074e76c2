"""The simulated arm probing ISO 10360-12 artefacts: a reference sphere and a length standard.

The artefacts are placed in the simulated workspace (:data:`SPHERE_POSITIONS_MM`,
:data:`LENGTH_PLACEMENTS_MM`, inside the volume the accuracy prediction covers). The
simulated operator follows the procedure's instructions (:meth:`ProbingOperator.instruct`):
for a surface point it brings the probe ball into contact with the sphere at the direction
named, its centre on the surface normal at ``R + r`` from the sphere's centre plus Gaussian
probing noise along the normal (:data:`PROBING_NOISE_MM`, 1 sigma), the shoulder and elbow
solved for the true arm from the articulation named (or a varied wrist), then holds still; for
an end of the length standard it seats the ball in that end's cone (the same noise per axis).
The readings are what the simulated encoders report: quantised to :data:`COUNTS_PER_REV`.

:class:`SimulatedProbingSource` is an encoder source like any other: samples at
:data:`SAMPLE_HZ` on a clock of its own (each read advances it one period, so a whole
reverification runs in seconds of compute, on the samples' timestamps alone).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from armcal.base.errors import ConfigError
from armcal.calib.inverse import reach
from armcal.drivers.base import (
    N_JOINTS,
    EncoderSource,
    EncoderStatus,
    JointScaling,
    Sample,
    wrap_deg,
)
from armcal.sim_fixtures.arm import READING_SPAN_DEG

#: The reference sphere's true diameter and the probe ball's (mm): what their certificates say.
SPHERE_DIAMETER_MM = 25.0
PROBE_DIAMETER_MM = 3.0
#: Where the sphere is placed (mm, base frame): two positions for P_Size/P_Form, one for L_Dia.
SPHERE_POSITIONS_MM = {
    "1": (430.0, 120.0, 40.0),
    "2": (330.0, -300.0, 110.0),
    "ldia": (450.0, -60.0, 60.0),
}
#: The length standard: a 300 mm bar with cone ends, its true length at 20 deg C.
STANDARD_LENGTHS_MM = {"L300": 300.0}
#: Seven placements of its first end (mm) and its direction: along x, y, z and diagonals, every
#: end inside the volume the calibration's accuracy is predicted over (the Table 1 profile's
#: workspace test points, armcal.calib.volumetric: 464 to 596 mm from the base axis, -244 to
#: 527 mm high; tests/test_iso10360_sequence.py checks it).
LENGTH_PLACEMENTS_MM = {
    "1": ((-150.0, -480.0, 60.0), "x"),
    "2": ((500.0, -150.0, 40.0), "y"),
    "3": ((480.0, 50.0, -110.0), "z"),
    "4": ((330.0, -380.0, -40.0), "xy"),
    "5": ((-106.0, 480.0, -60.0), "xz"),
    "6": ((480.0, -106.0, -80.0), "yz"),
    "7": ((330.0, -420.0, -90.0), "xyz"),
}
_AXES = {
    "x": (1.0, 0.0, 0.0),
    "y": (0.0, 1.0, 0.0),
    "z": (0.0, 0.0, 1.0),
    "xy": (1.0, 1.0, 0.0),
    "xz": (1.0, 0.0, 1.0),
    "yz": (0.0, 1.0, 1.0),
    "xyz": (1.0, 1.0, 1.0),
}
#: Gaussian scatter of the ball centre at contact, along the normal (mm, 1 sigma).
PROBING_NOISE_MM = 0.0005
#: Resolution of the probing simulator's encoders (22 bits, 0.31 arc s): the quantisation of
#: the cone simulator's 19 bits alone spreads a sphere's points over about 7 um of form, more than
#: half a 10 um MPE; an arm sold against such MPEs has encoders this fine or finer.
COUNTS_PER_REV = 1 << 22
#: Samples per second of the simulated encoders.
SAMPLE_HZ = 100.0
#: The wrist (joints 4 to 6, deg) the simulated operator starts each named articulation from.
ARTICULATION_WRISTS_DEG = (
    (0.0, 60.0, 0.0),
    (90.0, 60.0, 0.0),
    (-90.0, -60.0, 45.0),
    (180.0, 45.0, -90.0),
    (45.0, -45.0, 90.0),
)


def length_ends_mm(placement: str) -> tuple[np.ndarray, np.ndarray]:
    """The two cone points (mm) of the standard at ``placement``: ``a`` and ``b`` 300 mm apart."""
    if placement not in LENGTH_PLACEMENTS_MM:
        raise ConfigError(f"no simulated placement {placement!r} of the length standard")
    start, axis = LENGTH_PLACEMENTS_MM[placement]
    direction = np.array(_AXES[axis]) / np.linalg.norm(_AXES[axis])
    a = np.array(start)
    return a, a + STANDARD_LENGTHS_MM["L300"] * direction


class ProbingOperator:
    """Callable ``motion(t_s) -> (6,)`` readings (deg) of an operator who probes as told."""

    def __init__(
        self,
        truth: np.ndarray,
        *,
        seed: int = 0,
        move_s: float = 0.6,
        noise_mm: float = PROBING_NOISE_MM,
        sphere_diameter_mm: float = SPHERE_DIAMETER_MM,
        probe_diameter_mm: float = PROBE_DIAMETER_MM,
    ) -> None:
        self.truth = np.asarray(truth, dtype=float)
        self._rng = np.random.default_rng(seed)
        self.move_s, self.noise_mm = move_s, noise_mm
        self._contact_radius_mm = (sphere_diameter_mm + probe_diameter_mm) / 2.0
        rest = self._solve(np.array(SPHERE_POSITIONS_MM["1"]) + np.array([0.0, 0.0, 60.0]), None)
        self._from, self._to, self._t0, self._now = rest, rest, 0.0, 0.0

    def __call__(self, t_s: float) -> np.ndarray:
        self._now = t_s
        s = np.clip((t_s - self._t0) / self.move_s, 0.0, 1.0)
        s = s * s * (3.0 - 2.0 * s)
        return self._from + (self._to - self._from) * s

    def instruct(self, instruction: Mapping[str, object]) -> None:
        """Do what a prompt says, starting now:

        - ``{"op": "probe", "sphere": "1", "direction": [x, y, z], "articulation": k}``: touch
          the sphere at that position in that direction (``articulation`` 1-based, or absent:
          any comfortable wrist);
        - ``{"op": "seat", "placement": "3", "end": "a"}``: seat the ball in that end's cone.

        Other instructions are ignored.
        """
        op = instruction.get("op")
        if op == "probe":
            sphere = str(instruction.get("sphere"))
            if sphere not in SPHERE_POSITIONS_MM:
                return
            direction = np.asarray(instruction.get("direction"), dtype=float)
            direction = direction / np.linalg.norm(direction)
            radius = self._contact_radius_mm + self._rng.normal(0.0, self.noise_mm)
            target = np.array(SPHERE_POSITIONS_MM[sphere]) + radius * direction
            articulation = instruction.get("articulation")
            index = int(str(articulation)) - 1 if articulation is not None else None
        elif op == "seat" and instruction.get("end") in ("a", "b"):
            a, b = length_ends_mm(str(instruction.get("placement")))
            target = (a if instruction.get("end") == "a" else b) + self._rng.normal(
                0.0, self.noise_mm, 3
            )
            index = None
        else:
            return
        here = self(self._now)
        self._from, self._to, self._t0 = here, self._solve(target, index), self._now

    def _solve(self, target_mm: np.ndarray, articulation: int | None) -> np.ndarray:
        """Readings of the true arm with its ball centre on ``target_mm``."""
        for _ in range(200):
            start = self._rng.uniform(-1.0, 1.0, N_JOINTS) * READING_SPAN_DEG
            if articulation is not None:
                wrist = ARTICULATION_WRISTS_DEG[articulation % len(ARTICULATION_WRISTS_DEG)]
                start[3:] = np.array(wrist) + self._rng.uniform(-3.0, 3.0, 3)
            r = reach(self.truth, target_mm[None], start[None])[0]
            if not np.isnan(r).any():
                return r
        raise ConfigError(f"the simulated arm cannot reach {np.round(target_mm, 1).tolist()} mm")


class SimulatedProbingSource(EncoderSource):
    """The simulated encoders of an arm moved by ``motion``, on a clock of their own."""

    def __init__(
        self,
        motion: ProbingOperator,
        *,
        counts_per_rev: int = COUNTS_PER_REV,
        start_s: float = 1.0e9,
    ) -> None:
        super().__init__(JointScaling((counts_per_rev,) * N_JOINTS))
        self.motion = motion
        self._cpr = counts_per_rev
        self._start_s, self._tick = start_s, 0

    def _open_internal(self) -> None:
        self._tick = 0

    def _read_internal(self, timeout_s: float) -> Sample:
        self._tick += 1
        t = self._tick / SAMPLE_HZ
        angles = wrap_deg(self.motion(t))
        counts = np.round(angles / 360.0 * self._cpr).astype(np.int64)
        quantised = wrap_deg(counts * 360.0 / self._cpr)
        return Sample(
            self._start_s + t,
            quantised,
            tuple(int(c) for c in counts),
            (EncoderStatus.OK,) * N_JOINTS,
        )

    def _close_internal(self) -> None:
        pass
