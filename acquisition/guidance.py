"""Guided capture: per-joint coverage, specific prompts, and a stop rule on the predicted accuracy.

A :class:`Guide` sits on the acquisition runner (its ``guide`` callback) and watches what the
capture machine captures:

- **coverage**: per joint, the arc its readings cover in the current seat (wrap-aware). A joint
  that swung less than its :attr:`GuidanceSettings.swing_deg` is named ("joint 4 has covered
  40 deg in seat A; swing it through at least 180 deg"), the one furthest short first;
- **forecast**: after every capture the poses go to a worker thread (never the reading loop),
  which fits them and predicts the accuracy (:class:`armcal.calib.forecast.LiveForecast`,
  warm-started from the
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
  worst point error (and with a bar the worst length error) is below it; the guide keeps the
  range of poses the target needs (:func:`armcal.calib.forecast.poses_needed`) and says once,
  when its high end (more poses only like those so far) is beyond ``max_poses``, what helps
  more than more poses.

Prompts carry an ``instruction`` for an operator that reads them (the simulated operator,
``armcal.sim_fixtures.motion``); a person reads the message.
"""

from __future__ import annotations

import multiprocessing
import threading
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from armcal.acquisition.capture import CaptureMachine, CaptureState
from armcal.acquisition.capture_events import CaptureEvent, EventKind
from armcal.base.blas import limit_blas_threads
from armcal.base.errors import ArmcalError, ConfigError
from armcal.calib.forecast import (
    DEFAULT_SWING_DEG,
    Forecast,
    ForecastFunction,
    LiveForecast,
    PosesNeeded,
    Prediction,
    poses_needed,
)
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference
from armcal.calib.volume import COVERAGE


def joint_coverage_deg(readings_deg: np.ndarray) -> np.ndarray:
    """(6,) arc (deg) covered by each joint's readings (N, 6): 360 minus the largest gap
    between neighbouring readings on the circle, so a swing across +-180 counts as one arc."""
    readings = np.asarray(readings_deg, dtype=float)
    if len(readings) < 2:
        return np.zeros(readings.shape[1] if readings.ndim == 2 else 6)
    a = np.sort(np.mod(readings, 360.0), axis=0)
    gaps = np.diff(np.concatenate([a, a[:1] + 360.0]), axis=0)
    return 360.0 - gaps.max(axis=0)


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
        self._pool.submit(int)  # start the worker now: its forecast builds its test points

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
    beyond_ceiling: bool = False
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
        #: The poses the target needs, by the latest forecast (None: no target or ceiling).
        self.needed: PosesNeeded | None = None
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
            machine.judge_by(update.forecast.parameters)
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
            out += self._needs(machine, update, target, t)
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

    def _needs(
        self, machine: CaptureMachine, update: Update, target: float, t: float
    ) -> list[CaptureEvent]:
        """:attr:`needed` from the latest forecast; once, when poses only like those so far
        would need more than ``max_poses``, what helps more than more poses."""
        ceiling = machine.settings.max_poses
        assert update.forecast is not None
        if ceiling is None:
            return []
        settings = machine.settings
        self.needed = needed = poses_needed(
            worst_um(update.forecast.prediction),
            target,
            update.seat_counts,
            settings.seats,
            settings.poses_per_seat,
        )
        if needed.about <= ceiling or self._said.beyond_ceiling:
            return []
        self._said.beyond_ceiling = True
        text = (
            f"target {target:g} um: {needed_text(needed, ceiling)} (max poses); more seats, "
            "wider swings or a bar help more than more poses"
        )
        return [_prompt(text, t, machine.seat, None)]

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


def needed_text(needed: PosesNeeded, ceiling: int | None = None) -> str:
    """``poses needed: 80 to about 598 of at most 320`` (and the seats the forecast knows
    nothing of yet)."""
    if needed.about <= needed.least:
        text = f"poses needed: {needed.least}"
    else:
        text = f"poses needed: {needed.least} to about {needed.about}"
    if ceiling is not None:
        text += f" of at most {ceiling}"
    if needed.missing:
        text += f" ({', '.join(needed.missing)} not in the forecast yet)"
    return text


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
