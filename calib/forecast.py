"""The guided capture's live forecast: each new pose's fit, its predicted accuracy, and what
more poses would make of it. Calibration maths (no I/O): :mod:`armcal.acquisition.guidance`
runs it on a worker thread or in a worker process, and stops the capture on it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from armcal.calib.identifiability import covariance_of_normal
from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.inverse import reach
from armcal.calib.kinematics import tip_points
from armcal.calib.leastsq import fit_least_squares
from armcal.calib.parameters import index_of
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference, ResidualModel
from armcal.calib.volumetric import (
    TestPoints,
    fit_errors,
    normal_matrix,
    tip_jacobian,
    workspace_poses,
)

#: Least arc (deg) each joint should cover in a seat; None: the joint follows the others
#: (on the Table 1 arm the shoulder and elbow keep the tip in the cone).
DEFAULT_SWING_DEG: tuple[float | None, ...] = (None, None, None, 180.0, 120.0, 180.0)


class Prediction(Protocol):
    """What the guide reads of a prediction (``armcal.calib.volumetric.AccuracyPrediction``)."""

    @property
    def worst_point_um(self) -> float: ...

    @property
    def worst_length_um(self) -> float | None: ...


@dataclass(frozen=True)
class Forecast:
    """A prediction from the poses so far, and the worst error (um, upper bound) ``what_if_poses``
    more poses like the latest in each seat would leave."""

    prediction: Prediction
    what_if_um: Mapping[str, float]
    #: The live fit's parameters (27,), if any: the capture's display parameters from then on.
    parameters: np.ndarray | None = None
    #: Per joint (1-based), the worst error with ``what_if_poses`` poses in seat ``seat`` (the
    #: latest pose's) like its latest but with that joint swung further (the tip kept there).
    joint_what_if_um: Mapping[int, float] = field(default_factory=dict)
    seat: str | None = None


#: ``forecast(data) -> Forecast``; raises ArmcalError while the data cannot support a fit.
ForecastFunction = Callable[[PoseData], Forecast]

#: More poses per seat the forecast's what-if adds (copies of the seat's latest).
WHAT_IF_POSES = 10
#: The live fit: least squares alone, every pose used (no hold-out): tens of ms.
LIVE_FIT = IdentifySettings(algorithm="lm", holdout_fraction=0.0)


#: A cold forecast again (outlier screening, the free parameters chosen, least squares from
#: nominal) once the poses grew by this factor since the last cold one.
COLD_GROWTH = 1.5


def forecast_poses(
    profile: ArmProfile,
    lengths: tuple[LengthReference, ...],
    data: PoseData,
    *,
    what_if_poses: int = WHAT_IF_POSES,
    swing_deg: tuple[float | None, ...] = DEFAULT_SWING_DEG,
) -> Forecast:
    """One cold forecast of ``data``: :class:`LiveForecast`'s first call (see there)."""
    return LiveForecast(profile, lengths, what_if_poses=what_if_poses, swing_deg=swing_deg)(data)


@dataclass(frozen=True)
class _Fit:
    """The live fit a warm forecast starts from."""

    parameters: np.ndarray
    free: np.ndarray
    seat_names: tuple[str, ...]
    refs: tuple[LengthReference, ...]
    poses: int
    cold_poses: int


class LiveForecast:
    """The guide's forecast, warm-started so that it can follow every pose.

    Each call fits the poses so far by least squares, predicts the accuracy (as
    :func:`armcal.calib.volumetric.predict_from_data`, noise from the fit's residuals), per seat
    the prediction with ``what_if_poses`` more poses like its latest, and per wrist joint (those
    of ``swing_deg`` with a swing) the prediction with those poses of the latest pose's seat
    turned by +-half that joint's swing, the tip kept on the seat's mean by the fitted arm's
    inverse kinematics (:func:`armcal.calib.inverse.reach`): which pose direction would help
    most. A bar counts once both its seats have poses.

    The first call is cold (:func:`armcal.calib.identify.identify`: outlier screening, the free
    parameters chosen, least squares from nominal), and so is a call after the seats or bars
    changed, poses were taken back, or the poses grew by ``COLD_GROWTH`` since the last cold one.
    The others start least squares from the previous fit, with its free parameters, on every
    pose (new poses are not screened). Every call computes each pose's tip Jacobian once: the
    what-ifs add their poses' rows to the normal matrix and share the test points' Jacobians.
    The figures agree with a cold forecast of the same poses within 2 % (tests/test_guidance.py).
    """

    def __init__(
        self,
        profile: ArmProfile,
        lengths: tuple[LengthReference, ...] = (),
        *,
        what_if_poses: int = WHAT_IF_POSES,
        swing_deg: tuple[float | None, ...] = DEFAULT_SWING_DEG,
    ) -> None:
        self.profile, self.lengths = profile, lengths
        self.what_if_poses, self.swing_deg = what_if_poses, swing_deg
        self._fit: _Fit | None = None
        workspace_poses(profile)  # built now (about a second), while the first poses come in

    def __call__(self, data: PoseData) -> Forecast:
        seats = set(data.seat_names)
        refs = tuple(r for r in self.lengths if {r.first, r.second} <= seats)
        fit = self._fit
        warm = (
            fit is not None
            and fit.refs == refs
            and fit.seat_names == tuple(data.seat_names)
            and fit.poses <= len(data) < COLD_GROWTH * fit.cold_poses
        )
        if warm:
            assert fit is not None
            model = ResidualModel(data, refs, base=fit.parameters.copy(), free=fit.free)
            x = model.full(fit_least_squares(model, fit.parameters[fit.free]).x)[0]
            free, cold_poses = fit.free, fit.cold_poses
        else:
            result = identify(data, self.profile, lengths=refs, settings=LIVE_FIT)
            x, free = result.parameters, np.array([index_of(n) for n in result.free])
            cold_poses = len(data)
        self._fit = _Fit(x, free, tuple(data.seat_names), refs, len(data), cold_poses)
        return self._forecast(data, refs, x, free)

    def _forecast(
        self, data: PoseData, refs: tuple[LengthReference, ...], x: np.ndarray, free: np.ndarray
    ) -> Forecast:
        names = list(data.seat_names)
        pairs = [(names.index(r.first), names.index(r.second)) for r in refs]
        errors = fit_errors(self.profile, x, data, refs, free)  # noise per seat, held bias
        noise_mm = float(np.sqrt(np.mean(np.square(list(errors.noise_by_seat_mm.values())))))
        seat = str(data.seats[-1])
        here = np.flatnonzero(data.seats == seat)
        latest = data.readings_deg[here[-self.what_if_poses :]]
        # the poses each what-if adds, by seat index: more like each seat's latest, then the
        # latest seat's turned by each wrist joint
        added: list[tuple[str | int, int, np.ndarray]] = [
            (s, i, data.readings_deg[np.flatnonzero(data.seats == s)[-self.what_if_poses :]])
            for i, s in enumerate(names)
        ]
        centre = tip_points(x, data.readings_deg[here])[0].mean(axis=0)
        sign = np.where(np.arange(len(latest)) % 2 == 0, 1.0, -1.0)
        swung = [j for j, swing in enumerate(self.swing_deg) if swing is not None]
        starts = np.repeat(latest[None], len(swung), axis=0)  # (joints, poses, 6)
        for k, j in enumerate(swung):
            starts[k, :, j] += sign * self.swing_deg[j] / 2.0  # type: ignore[operator]
        flat = starts.reshape(-1, 6)  # every joint's turned poses in one solve
        # solved to 1e-10 mm, a tenth of REACHED_MM: the what-ifs need no more, and stop early
        turned_all = reach(x, np.repeat(centre[None], len(flat), axis=0), flat, stop_mm=1e-10)
        for k, j in enumerate(swung):
            turned = turned_all.reshape(starts.shape)[k]
            turned = turned[~np.isnan(turned).any(axis=1)]
            if len(turned):
                added.append((j + 1, names.index(seat), turned))
        readings = np.concatenate([data.readings_deg, *(a for _, _, a in added)])
        jac = tip_jacobian(x, free, readings)  # every pose's, once
        tips = tip_points(x, readings)[0]
        points = TestPoints.at(self.profile, x, free, scale_held=not refs)
        n = len(data)

        def cov(rows: np.ndarray, seat_index: np.ndarray) -> np.ndarray:
            normal = normal_matrix(jac[rows], tips[rows], seat_index, pairs)
            return covariance_of_normal(normal, noise_mm**2)[0]

        base = np.arange(n)
        accuracy = points.predict(errors)
        what_if: dict[str, float] = {}
        joint_what_if: dict[int, float] = {}
        offset = n
        for key, index, poses in added:
            rows = np.concatenate([base, np.arange(offset, offset + len(poses))])
            offset += len(poses)
            seat_index = np.concatenate([data.seat_index, np.full(len(poses), index)])
            worst = points.worst_um(replace(errors, cov=cov(rows, seat_index)))
            if isinstance(key, str):
                what_if[key] = worst
            else:
                joint_what_if[key] = worst
        return Forecast(accuracy, what_if, x, joint_what_if, seat)


@dataclass(frozen=True)
class PosesNeeded:
    """The poses a target needs, as a range. ``least``: the poses the capture cannot stop
    before (every seat of the plan with its least), the low end: a seat still to come, or
    poses wider than those so far, can cut the error far faster than more of the same.
    ``about``: where the error falling as 1/sqrt(N) puts it, the high end: more poses only
    like those so far. ``bench/poses_needed.py`` checks both against the poses actually
    needed; a guided run at 80x24 reached 8 um at 117 poses where ``about`` said 598 at 82."""

    least: int
    about: int
    #: Seats of the plan with no poses in the forecast yet (the high end knows nothing of them).
    missing: tuple[str, ...] = ()


def poses_needed(
    worst_um: float,
    target_um: float,
    counts: Mapping[str, int],
    plan_seats: tuple[str, ...],
    least_per_seat: int,
) -> PosesNeeded:
    """The range of poses needed for a forecast of ``worst_um`` from poses ``counts`` (per seat)
    to reach ``target_um``, in a plan of ``plan_seats`` with ``least_per_seat`` each."""
    poses = sum(counts.values())
    least = max(poses, sum(max(counts.get(s, 0), least_per_seat) for s in plan_seats))
    about = max(least, math.ceil(poses * (worst_um / target_um) ** 2))
    missing = tuple(s for s in plan_seats if not counts.get(s))
    return PosesNeeded(least, about, missing)
