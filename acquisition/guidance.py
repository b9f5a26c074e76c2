"""Guided capture: per-joint coverage, specific prompts, and a stop rule on the predicted accuracy.

A :class:`Guide` sits on the acquisition runner (its ``guide`` callback) and watches what the
capture machine captures:

- **coverage**: per joint, the arc its readings cover in the current seat (wrap-aware). A joint
  that swung less than its :attr:`GuidanceSettings.swing_deg` is named ("joint 4 has covered
  40 deg in seat A; swing it through at least 180 deg"), the one furthest short first;
- **forecast**: after every capture the poses go to a worker thread (never the reading loop),
  which fits them and predicts the accuracy (:class:`LiveForecast`, warm-started from the
  previous fit; in a worker process of its own with :class:`ProcessForecast`, off the reading
  process's GIL): upper bounds (95 %) on the worst point error and worst length error, and what
  ``what_if_poses`` more poses in each seat would make of it. The fit becomes the machine's
  display parameters: the live error and the live tip-spread check
  (:mod:`armcal.acquisition.tip_spread`) then judge by it, not by nominal, whose mm-sized errors
  vary with the wrist and made a wider swing look like an unseated probe;
- **seats**: once every seat has its least poses, after ``stay_poses`` in a seat the guide sends
  the probe to the seat whose poses the forecast says would help most, naming the far end of a
  bar when that is the one, and says when more poses pay off little anywhere (a new seat at
  another height or reach would help more);
- **stop**: with a target, the capture ends (:meth:`CaptureMachine.finish`) once the predicted
  worst point error (and with a bar the worst length error) is below it; the guide says when the
  target looks out of reach of ``max_poses``.

Prompts carry an ``instruction`` for an operator that reads them (the simulated operator,
``armcal.sim_fixtures.motion``); a person reads the message.
"""

from __future__ import annotations

import math
import multiprocessing
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from armcal.acquisition.capture import CaptureEvent, CaptureMachine, CaptureState, EventKind
from armcal.base.blas import limit_blas_threads
from armcal.base.errors import ArmcalError, ConfigError
from armcal.calib.identifiability import covariance_of_normal
from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.inverse import reach
from armcal.calib.kinematics import tip_points
from armcal.calib.leastsq import fit_least_squares
from armcal.calib.parameters import index_of
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference, ResidualModel
from armcal.calib.volumetric import COVERAGE, TestPoints, fit_errors, normal_matrix, tip_jacobian

#: Least arc (deg) each joint should cover in a seat; None: the joint follows the others
#: (on the Table 1 arm the shoulder and elbow keep the tip in the cone).
DEFAULT_SWING_DEG: tuple[float | None, ...] = (None, None, None, 180.0, 120.0, 180.0)


def joint_coverage_deg(readings_deg: np.ndarray) -> np.ndarray:
    """(6,) arc (deg) covered by each joint's readings (N, 6): 360 minus the largest gap
    between neighbouring readings on the circle, so a swing across +-180 counts as one arc."""
    readings = np.asarray(readings_deg, dtype=float)
    if len(readings) < 2:
        return np.zeros(readings.shape[1] if readings.ndim == 2 else 6)
    a = np.sort(np.mod(readings, 360.0), axis=0)
    gaps = np.diff(np.concatenate([a, a[:1] + 360.0]), axis=0)
    return 360.0 - gaps.max(axis=0)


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


class ProcessForecast:
    """A :class:`LiveForecast` in a worker process of its own (spawned: a fresh interpreter), so
    the fits never hold the reading process's GIL: the encoder readers and the screen keep
    their pace however long a forecast takes. Call it like a :data:`ForecastFunction` (it
    blocks the calling thread, the :class:`ForecastWorker`'s, not the GIL); :meth:`close` ends
    the process."""

    def __init__(self, profile: ArmProfile, lengths: tuple[LengthReference, ...] = ()) -> None:
        self._pool = ProcessPoolExecutor(
            max_workers=1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_worker,
            initargs=(profile, lengths),
        )

    def __call__(self, data: PoseData) -> Forecast:
        return self._pool.submit(_worker_forecast, data).result()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


#: The worker process's forecast: its warm start lives there, between calls.
_worker_live: LiveForecast | None = None


def _start_worker(profile: ArmProfile, lengths: tuple[LengthReference, ...]) -> None:
    global _worker_live
    limit_blas_threads()
    _worker_live = LiveForecast(profile, lengths)


def _worker_forecast(data: PoseData) -> Forecast:
    assert _worker_live is not None
    return _worker_live(data)


def worst_um(prediction: Prediction) -> float:
    """The larger of the worst point and worst length errors (um): what a target must beat."""
    return max(prediction.worst_point_um, prediction.worst_length_um or 0.0)


@dataclass(frozen=True)
class GuidanceSettings:
    """What the guide asks for; units in the names."""

    #: End the capture when the upper bound (95 %) of the worst error over the test volume is
    #: below this (None: no stop): the bound, not an estimate, so the truth keeps to it.
    target_um: float | None = None
    #: Least arc per joint in a seat (None: no prompt for that joint).
    swing_deg: tuple[float | None, ...] = DEFAULT_SWING_DEG
    #: Poses in a seat before its coverage is judged.
    coverage_after: int = 6
    #: Poses between two prompts about the same joint in the same seat.
    repeat_after: int = 10
    #: Poses in a seat, in the open-ended phase, before moving on is suggested.
    stay_poses: int = 10
    #: More poses no longer pay off when ``stay_poses`` more anywhere would cut the forecast
    #: by less than this fraction.
    flat_fraction: float = 0.03
    #: Duplicates in a row before the operator is asked for new poses.
    duplicates_in_a_row: int = 2
    #: Bar placements: their far ends are named, and their length errors judged.
    lengths: tuple[LengthReference, ...] = ()

    def __post_init__(self) -> None:
        if self.target_um is not None and not self.target_um > 0:
            raise ConfigError(f"target_um must be positive, got {self.target_um!r}")
        if len(self.swing_deg) != 6:
            raise ConfigError("swing_deg needs one value (or None) per joint")


@dataclass(frozen=True)
class Update:
    """One forecast by the worker: for how many poses, how long it took, or why it failed."""

    poses: int
    seat_counts: Mapping[str, int]
    forecast: Forecast | None
    duration_s: float
    error: str | None = None
    #: When it began (s since the epoch): what a fault at that time can be laid against.
    started_s: float = 0.0


class ForecastWorker:
    """Runs a forecast on a thread of its own on the newest poses submitted; submitting while
    one runs replaces the pending poses, so the reading loop never waits."""

    def __init__(self, forecast: ForecastFunction) -> None:
        self._forecast = forecast
        self._cond = threading.Condition()
        self._pending: PoseData | None = None
        self._done: Update | None = None
        self._closed = False
        self._busy = False
        self._thread = threading.Thread(target=self._run, name="armcal-guidance", daemon=True)
        self._thread.start()

    def submit(self, data: PoseData) -> None:
        with self._cond:
            self._pending = data
            self._cond.notify()

    def take(self) -> Update | None:
        """The newest finished update, once (None: nothing new)."""
        with self._cond:
            update, self._done = self._done, None
            return update

    def wait_idle(self, timeout_s: float) -> bool:
        """Block until nothing is pending or running (for tests and the end of a run)."""
        with self._cond:
            return self._cond.wait_for(lambda: not self._busy and self._pending is None, timeout_s)

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join()

    def _run(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._closed or self._pending is not None)
                if self._closed:
                    return
                data, self._pending, self._busy = self._pending, None, True
            assert data is not None
            counts = {s: int(np.sum(data.seats == s)) for s in data.seat_names}
            start_s, started_s = time.perf_counter(), time.time()
            forecast, error = None, None
            try:  # too few poses for a fit yet, most often
                forecast = self._forecast(data)
            except (ArmcalError, ValueError, np.linalg.LinAlgError) as err:
                error = str(err)
            took_s = time.perf_counter() - start_s
            update = Update(len(data), counts, forecast, took_s, error, started_s)
            with self._cond:
                self._done, self._busy = update, False
                self._cond.notify_all()


@dataclass
class _Said:
    """What the guide last said, so it does not repeat itself every pose."""

    joint: dict[tuple[str, int], int] = field(default_factory=dict)
    move_from: tuple[str, int] | None = None
    out_of_reach: bool = False
    flat: bool = False
    duplicates: int = 0


class Guide:
    """The runner's ``guide`` callback: coverage prompts, forecasts, seat advice, the stop rule.

    :param settings: what to ask for.
    :param forecast: run on the worker after every capture (a :class:`ProcessForecast`, or
        :func:`forecast_poses` bound to a profile); None: coverage prompts only.
    """

    def __init__(self, settings: GuidanceSettings, forecast: ForecastFunction | None) -> None:
        self.settings = settings
        self.worker = None if forecast is None else ForecastWorker(forecast)
        #: Every finished update, in order.
        self.updates: list[Update] = []
        self._said = _Said()
        #: The out-of-reach notice while the latest forecast is out of reach (else None).
        self.notice: str | None = None
        #: Pose count of the current seat when the guide last saw the seat change.
        self._seat_entry: tuple[str, int] | None = None

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()

    @property
    def latest(self) -> Update | None:
        """The newest update with a forecast."""
        return next((u for u in reversed(self.updates) if u.forecast), None)

    def summary_lines(self) -> list[str]:
        """How the guided capture ended: the last forecast against the target, update times."""
        latest = self.latest
        if latest is None or latest.forecast is None:
            return []
        prediction = latest.forecast.prediction
        target = self.settings.target_um
        line = f"predicted accuracy after {latest.poses} poses: {prediction_text(prediction)}"
        if target is not None:
            reached = self._reached(prediction, target)
            line += f"; target {target:g} um {'reached' if reached else 'NOT reached'}"
        times_ms = np.array([u.duration_s for u in self.updates if u.forecast]) * 1000.0
        return [
            line,
            f"{len(times_ms)} forecast updates (fit + prediction, off the reading loop): "
            f"median {np.median(times_ms):.0f} ms, longest {times_ms.max():.0f} ms",
        ]

    def to_dict(self) -> dict:
        """For the journal: the target, the last forecast, the update times."""
        latest = self.latest
        prediction = (
            None if latest is None or latest.forecast is None else latest.forecast.prediction
        )
        return {
            "target_um": self.settings.target_um,
            "reached": (
                prediction is not None
                and self.settings.target_um is not None
                and self._reached(prediction, self.settings.target_um)
            ),
            "poses": None if latest is None else latest.poses,
            "worst_point_um": None if prediction is None else prediction.worst_point_um,
            "worst_length_um": None if prediction is None else prediction.worst_length_um,
            "update_ms": [round(u.duration_s * 1000.0, 1) for u in self.updates if u.forecast],
            # when each ran (s since the epoch): faults can be laid against the forecasts
            "update_spans_s": [
                [round(u.started_s, 3), round(u.started_s + u.duration_s, 3)]
                for u in self.updates
                if u.forecast
            ],
        }

    def __call__(
        self, machine: CaptureMachine, events: Sequence[CaptureEvent]
    ) -> list[CaptureEvent]:
        out: list[CaptureEvent] = []
        captured = [e for e in events if e.kind is EventKind.CAPTURED and e.pose is not None]
        out += self._after_duplicates(machine, events)
        if captured:
            if self.worker is not None:
                self.worker.submit(_pose_data(machine))
            out += self.coverage_prompts(machine, captured[-1].timestamp_s)
        update = None if self.worker is None else self.worker.take()
        if update is not None and machine.state is not CaptureState.DONE:
            self.updates.append(update)
            t = time.time() if not captured else captured[-1].timestamp_s
            out += self.judge(machine, update, t)
        return out

    def _after_duplicates(
        self, machine: CaptureMachine, events: Sequence[CaptureEvent]
    ) -> list[CaptureEvent]:
        """Ask for new poses after ``duplicates_in_a_row`` duplicates and no capture between."""
        for event in events:
            if event.kind is EventKind.CAPTURED:
                self._said.duplicates = 0
            elif event.kind is EventKind.DUPLICATE:
                self._said.duplicates += 1
                if self._said.duplicates >= self.settings.duplicates_in_a_row:
                    self._said.duplicates = 0
                    text = f"the last poses in seat {machine.seat} repeat earlier ones: new poses"
                    return [_prompt(text, event.timestamp_s, machine.seat, {"op": "vary"})]
        return []

    # --- coverage ---------------------------------------------------------------------------

    def coverage_prompts(self, machine: CaptureMachine, t: float) -> list[CaptureEvent]:
        """The joint furthest short of its swing in the current seat, unless said lately."""
        seat = machine.seat
        readings = np.array([p.readings_deg for p in machine.poses if p.seat == seat])
        if len(readings) < self.settings.coverage_after:
            return []
        covered = joint_coverage_deg(readings)
        short = [
            ((swing - covered[j]) / swing, j, swing)
            for j, swing in enumerate(self.settings.swing_deg)
            if swing is not None and covered[j] < swing
        ]
        if not short:
            return []
        _, j, swing = max(short)
        latest = self.latest
        helps: Mapping[int, float] = {}
        if latest is not None and latest.forecast is not None and latest.forecast.seat == seat:
            helps = latest.forecast.joint_what_if_um
        ranked = [(helps[k + 1], k, swing_k) for _, k, swing_k in short if k + 1 in helps]
        if ranked:  # the forecast says which of the short joints would help most
            _, j, swing = min(ranked)
        last = self._said.joint.get((seat, j))
        if last is not None and len(readings) - last < self.settings.repeat_after:
            return []
        self._said.joint[seat, j] = len(readings)
        text = (
            f"joint {j + 1} has covered {covered[j]:.0f} deg in seat {seat}; "
            f"swing it through at least {swing:.0f} deg"
        )
        if ranked:
            text += f" (poses that way: predicted {helps[j + 1]:.1f} um)"
        instruction = {"op": "swing", "joint": j + 1, "range_deg": swing}
        return [_prompt(text, t, seat, instruction)]

    # --- forecasts --------------------------------------------------------------------------

    def judge(self, machine: CaptureMachine, update: Update, t: float) -> list[CaptureEvent]:
        """Say what the forecast says; end the capture when the target is reached."""
        if update.forecast is None:
            return []
        if update.forecast.parameters is not None:
            # the live error and the tip-spread check judge by the fit from now on: um, not mm
            machine.display_params = update.forecast.parameters
        prediction = update.forecast.prediction
        target = self.settings.target_um
        text = f"predicted {prediction_text(prediction)}"
        text += f" ({update.poses} poses; update {update.duration_s * 1000:.0f} ms)"
        if target is not None:
            text += f"; target {target:g} um"
        figures = {
            "worst_point_um": prediction.worst_point_um,
            "worst_length_um": prediction.worst_length_um,
            "poses": update.poses,
            "update_ms": round(update.duration_s * 1000),
            "target_um": target,
        }
        out = [CaptureEvent(EventKind.PREDICTION, text, t, machine.seat, figures=figures)]
        open_ended = _open_ended(machine)
        if target is not None and open_ended and self._reached(prediction, target):
            text = f"target {target:g} um reached after {update.poses} poses: predicted "
            return out + machine.finish(text + prediction_text(prediction), t)
        if target is not None:
            out += self._reach(machine, prediction, update.poses, target, t)
        if open_ended:
            out += self.seat_advice(machine, update, t)
        return out

    def reached(self) -> bool:
        """The latest forecast beats the target (False without one)."""
        latest, target = self.latest, self.settings.target_um
        if latest is None or latest.forecast is None or target is None:
            return False
        return self._reached(latest.forecast.prediction, target)

    def _reached(self, prediction: Prediction, target: float) -> bool:
        if prediction.worst_point_um >= target:
            return False
        if not self.settings.lengths:
            return True
        return prediction.worst_length_um is not None and prediction.worst_length_um < target

    def _reach(
        self, machine: CaptureMachine, prediction: Prediction, poses: int, target: float, t: float
    ) -> list[CaptureEvent]:
        """Once: the target looks out of reach of ``max_poses`` (error falls as 1/sqrt(N));
        :attr:`notice` says so while the latest forecast still does."""
        ceiling = machine.settings.max_poses
        if ceiling is None:
            return []
        needed = math.ceil(poses * (worst_um(prediction) / target) ** 2)
        if needed <= ceiling:
            self.notice = None
            return []
        self.notice = (
            f"target {target:g} um looks out of reach: predicted {worst_um(prediction):.1f} um "
            f"with {poses} poses, about {needed} would be needed and at most {ceiling} are "
            "allowed (max poses); more seats, wider swings or a bar help more than more poses"
        )
        if self._said.out_of_reach:
            return []
        self._said.out_of_reach = True
        return [_prompt(self.notice, t, machine.seat, None)]

    # --- seats ------------------------------------------------------------------------------

    def seat_advice(self, machine: CaptureMachine, update: Update, t: float) -> list[CaptureEvent]:
        """Suggest the seat whose poses would help most once the current one pays off less."""
        assert update.forecast is not None
        seat = machine.seat
        here = update.seat_counts.get(seat, 0)
        if self._seat_entry is None or self._seat_entry[0] != seat:
            self._seat_entry = (seat, here)
        if here - self._seat_entry[1] < self.settings.stay_poses:
            return []
        what_if = update.forecast.what_if_um
        if seat not in what_if:
            return []
        now_um = worst_um(update.forecast.prediction)
        best = min(what_if, key=lambda s: what_if[s])
        out = []
        if now_um - what_if[best] < self.settings.flat_fraction * now_um and not self._said.flat:
            self._said.flat = True
            text = (
                f"more poses in seats {', '.join(what_if)} pay off little now (predicted "
                f"{now_um:.1f} um; {self.settings.stay_poses} more in the best seat: "
                f"{what_if[best]:.1f} um): a new seat at another height or reach would help more"
            )
            out.append(_prompt(text, t, seat, None))
        if best == seat or what_if[best] >= what_if[seat] or self._said.move_from == (seat, here):
            return out
        self._said.move_from = (seat, here)
        self._seat_entry = (seat, here)
        bar = next(
            (ref for ref in self.settings.lengths if {ref.first, ref.second} == {seat, best}),
            None,
        )
        where = f"the far end of the bar {bar.label()}, seat {best}" if bar else f"seat {best}"
        text = (
            f"seat {seat} pays off less now: {self.settings.stay_poses} more poses there "
            f"{what_if[seat]:.1f} um, in seat {best} {what_if[best]:.1f} um (now "
            f"{now_um:.1f} um); move the probe to {where}"
        )
        return [*out, _prompt(text, t, seat, {"op": "seat", "seat": best})]


def prediction_text(prediction: Prediction) -> str:
    """``worst point error 3.1 um, worst length error 4.0 um (upper bounds, 95 %)``."""
    text = f"worst point error {prediction.worst_point_um:.1f} um"
    if prediction.worst_length_um is not None:
        text += f", worst length error {prediction.worst_length_um:.1f} um"
    coverage = getattr(prediction, "coverage", COVERAGE)
    return text + f" (upper bounds, {100 * coverage:g} %)"


def _open_ended(machine: CaptureMachine) -> bool:
    """Every seat has its least poses and the capture goes on (``max_poses`` set)."""
    least = machine.settings.poses_per_seat
    return machine.settings.max_poses is not None and all(
        n >= least for n in machine.counts().values()
    )


def _pose_data(machine: CaptureMachine) -> PoseData:
    readings = np.array([p.readings_deg for p in machine.poses])
    return PoseData(readings, np.array([p.seat for p in machine.poses]))


def _prompt(
    text: str, t: float, seat: str, instruction: Mapping[str, object] | None
) -> CaptureEvent:
    return CaptureEvent(EventKind.PROMPT, text, t, seat, instruction=instruction)
