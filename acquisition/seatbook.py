"""The seats' book: the poses captured in each seat, their nominal tips, each seat's F, and which
seat a tip lies in.

Seat recognition uses the tips computed with the profile's nominal parameters (seats are
hundreds of mm apart, nominal errors a few mm); a seat's F and the live error use the machine's
display parameters, which a guided capture replaces with its latest fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from armcal.base.errors import ConfigError
from armcal.calib.kinematics import tip_points
from armcal.calib.metrics import seat_statistics
from armcal.calib.posedata import PoseData
from armcal.drivers.base import wrap_deg

if TYPE_CHECKING:  # the capture's types: the book files its poses by its settings' rules
    from armcal.acquisition.capture import CaptureSettings
    from armcal.acquisition.capture_events import CapturedPose


def joint_distance_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Joint-space distance (deg): norm of the wrapped differences; ``b`` may be (N, 6)."""
    return np.linalg.norm(wrap_deg(np.asarray(a) - np.asarray(b)), axis=-1)


def compile_kernels(params: np.ndarray) -> None:
    """Run the capture's tip and per-seat F kernels once on made-up poses with ``params`` (27,),
    before any encoder is read or a simulator's clock starts: numba compiles a kernel on its
    first call (about 2 s with a cold cache, longer on a slow or loaded CPU), and encoders read
    meanwhile pile up a backlog of samples behind the live ones."""
    made_up = PoseData(np.zeros((2, 6)), np.array(["warm-up"] * 2))
    tip_points(params, made_up.readings_deg[:1])
    seat_statistics(params, made_up)


@dataclass(frozen=True)
class OffSeat:
    """Why a still pose's tip is in no seat it may go to: it lies in seat ``near`` (another
    seat, without automatic seat changes), or ``distance_mm`` from the current seat's mean."""

    near: str | None
    distance_mm: float


class SeatBook:
    """Files captured poses by seat; knows each seat's mean tip, F, and when it is full.

    :param settings: the seats, the poses each takes (``poses_per_seat``, ``max_poses``), the
        separation of two poses (``min_separation_deg``) and the seat recognition
        (``seat_radius_mm``, ``auto_seat``).
    :param nominal: the profile's nominal parameters (27,), for the tips that tell the seats.
    """

    def __init__(self, settings: CaptureSettings, nominal: np.ndarray) -> None:
        self.settings = settings
        self.seats = settings.seats
        self.nominal = nominal
        self.poses: list[CapturedPose] = []
        self._tips: dict[str, list[np.ndarray]] = {s: [] for s in self.seats}
        self._seat_f: dict[str, float | None] = dict.fromkeys(self.seats)

    # --- filing -----------------------------------------------------------------------------

    def add(self, pose: CapturedPose, params: np.ndarray) -> None:
        """File a pose; its seat's F is recomputed with ``params``."""
        if pose.seat not in self._tips:
            raise ConfigError(f"a pose in seat {pose.seat!r}, not one of {self.seats}")
        self.poses.append(pose)
        self._tips[pose.seat].append(self.tip(np.array(pose.readings_deg)))
        self._update_seat_f(pose.seat, params)

    def pop(self, params: np.ndarray) -> CapturedPose:
        """Take the latest pose back; its seat's F is recomputed with ``params``."""
        pose = self.poses.pop()
        self._tips[pose.seat].pop()  # the seat's latest tip is this pose's
        self._update_seat_f(pose.seat, params)
        return pose

    def _update_seat_f(self, seat: str, params: np.ndarray) -> None:
        readings = self.readings(seat)
        self._seat_f[seat] = None
        if len(readings) >= 2:
            data = PoseData(readings, np.array([seat] * len(readings)))
            self._seat_f[seat] = seat_statistics(params, data)[0].objective_mm

    # --- reading ----------------------------------------------------------------------------

    def count(self, seat: str) -> int:
        return len(self._tips[seat])

    def counts(self) -> dict[str, int]:
        return {seat: len(tips) for seat, tips in self._tips.items()}

    def seat_f_mm(self, seat: str) -> float | None:
        """The seat's F = mean(E) + 3 std(E) over its poses (None: fewer than 2)."""
        return self._seat_f[seat]

    def readings(self, seat: str) -> np.ndarray:
        """The seat's poses' readings (n, 6), in capture order."""
        return np.array([p.readings_deg for p in self.poses if p.seat == seat]).reshape(-1, 6)

    def pace(self, seat: str, latest: int) -> tuple[float | None, float | None]:
        """(poses per minute, s for the seat's remaining poses) over its ``latest`` poses; None
        with fewer than 2."""
        times_s = [p.timestamp_s for p in self.poses if p.seat == seat][-latest:]
        if len(times_s) < 2 or times_s[-1] <= times_s[0]:
            return None, None
        per_s = (len(times_s) - 1) / (times_s[-1] - times_s[0])
        return 60.0 * per_s, max(self.settings.poses_per_seat - self.count(seat), 0) / per_s

    def tip(self, reading: np.ndarray) -> np.ndarray:
        """The nominal tip (3,) of one reading (6,) (deg)."""
        return tip_points(self.nominal, reading[None])[0, 0]

    def duplicate_of(self, seat: str, reading: np.ndarray) -> tuple[int, float] | None:
        """(index into :attr:`poses`, distance) of the seat's closest pose when it lies within
        ``min_separation_deg`` of ``reading``: the reading repeats it."""
        indices = [i for i, p in enumerate(self.poses) if p.seat == seat]
        if not indices:
            return None
        others = np.array([self.poses[i].readings_deg for i in indices])
        distances = joint_distance_deg(reading, others)
        k = int(np.argmin(distances))
        if distances[k] > self.settings.min_separation_deg:
            return None
        return indices[k], float(distances[k])

    def live_error_mm(self, seat: str, angles: np.ndarray, params: np.ndarray) -> float | None:
        """Distance of the tip of ``angles`` from the seat's mean tip, both computed with
        ``params`` (None: no pose in the seat yet)."""
        if not self._tips[seat]:
            return None
        tip = tip_points(params, angles[None])[0, 0]
        return float(np.linalg.norm(tip - self._mean_tip(seat, params)))

    def _mean_tip(self, seat: str, params: np.ndarray) -> np.ndarray:
        if params is self.nominal:
            return np.mean(self._tips[seat], axis=0)
        return tip_points(params, self.readings(seat))[0].mean(axis=0)

    def _tip_distance_mm(self, seat: str, tip: np.ndarray) -> float:
        if not self._tips[seat]:
            return math.inf
        return float(np.linalg.norm(tip - self._mean_tip(seat, self.nominal)))

    # --- seats ------------------------------------------------------------------------------

    def seat_of(self, reading: np.ndarray, current: str) -> str | OffSeat:
        """The seat a still pose belongs to while the probe should be in ``current``, by its
        nominal tip: a seat whose mean lies within ``seat_radius_mm`` (another one only with
        ``auto_seat``), ``current`` while it has no pose, else with ``auto_seat`` the next seat
        not yet started; or why none."""
        tip, radius_mm = self.tip(reading), self.settings.seat_radius_mm
        auto_seat = self.settings.auto_seat
        if self._tip_distance_mm(current, tip) <= radius_mm:
            return current
        near = [
            s for s in self.seats if s != current and self._tip_distance_mm(s, tip) <= radius_mm
        ]
        if near and auto_seat:
            return near[0]
        if near:
            return OffSeat(near[0], self._tip_distance_mm(current, tip))
        if not self._tips[current]:
            return current
        if auto_seat:
            fresh = next((s for s in self.seats if not self._tips[s]), None)
            if fresh is not None:
                return fresh
        return OffSeat(None, self._tip_distance_mm(current, tip))

    def full(self, seat: str) -> bool:
        """A seat takes no more poses: it has its ``poses_per_seat`` (while any seat lacks its
        own, with ``max_poses``), or ``max_poses`` are captured in all."""
        ceiling = self.settings.max_poses
        if ceiling is not None and len(self.poses) >= ceiling:
            return True
        if self.beyond_least():
            return False
        return len(self._tips[seat]) >= self.settings.poses_per_seat

    def beyond_least(self) -> bool:
        """With ``max_poses``, every seat has its ``poses_per_seat``: poses go anywhere."""
        return self.settings.max_poses is not None and all(
            len(tips) >= self.settings.poses_per_seat for tips in self._tips.values()
        )

    def least_poses(self) -> int:
        """The poses every seat's ``poses_per_seat`` make together."""
        return len(self.seats) * self.settings.poses_per_seat

    def all_full(self) -> bool:
        return all(self.full(s) for s in self.seats)

    def pending(self) -> list[str]:
        """The seats that still take poses, in capture order."""
        return [s for s in self.seats if not self.full(s)]
