"""The capture: its policy (the plan check, the pose ceiling, the seat change, the default
journal) and the acquisition itself, guided, cancellable, and saved on Ctrl-C."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from armcal.acquisition.capture import CaptureMachine, CaptureSettings, Progress
from armcal.acquisition.capture_events import CaptureEvent
from armcal.acquisition.guidance import GuidanceSettings, Guide, ProcessForecast
from armcal.acquisition.journal import Journal, SessionPlan
from armcal.acquisition.journal import plan_session as journal_plan
from armcal.acquisition.operator import InstructionListener
from armcal.acquisition.runner import AcquisitionRunner, ProgressCallback, RunResult
from armcal.api.context import JobContext
from armcal.api.defaults import DEFAULT_CEILING_FACTOR
from armcal.api.sources import Source
from armcal.base.errors import ConfigError, IdentificationError, NoAnswerError
from armcal.calib.identify import IdentifySettings, check_pose_counts
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.drivers.base import EncoderSource
from armcal.events import CaptureEvents, Emitter


def capture_settings(
    seats: Sequence[str],
    poses_per_seat: int = CaptureSettings.poses_per_seat,
    *,
    target_um: float | None = None,
    max_poses: int | None = None,
    simulated: bool = False,
    seat_change: str | None = None,
    **tuning: Any,
) -> CaptureSettings:
    """The capture of ``seats``: with a target and no ``max_poses``, a ceiling of
    :data:`DEFAULT_CEILING_FACTOR` times the least poses (a target out of reach must end);
    ``seat_change`` ``"auto"`` or ``"manual"``, default auto for a simulated arm (its operator
    seats the probe where the tip says) and manual for a real one (a person presses Enter).
    ``tuning``: the other :class:`CaptureSettings` fields (``hold_s``, ``still_tol_deg``, ...).

    :raises ConfigError: a setting out of its range.
    """
    seats = tuple(seats)
    if seat_change not in (None, "auto", "manual"):
        raise ConfigError(f"seat_change is 'auto' or 'manual', not {seat_change!r}")
    if max_poses is None and target_um is not None:
        max_poses = DEFAULT_CEILING_FACTOR * len(seats) * poses_per_seat
    return CaptureSettings(
        seats=seats,
        poses_per_seat=poses_per_seat,
        max_poses=max_poses,
        auto_seat=(seat_change or ("auto" if simulated else "manual")) == "auto",
        **tuning,
    )


def check_capture_plan(capture: CaptureSettings, identify: IdentifySettings) -> None:
    """Refuse, before the capture, a plan whose poses the identification would refuse.

    :raises ConfigError: too few poses per seat for the hold-out and the fit.
    """
    plan = dict.fromkeys(capture.seats, capture.poses_per_seat)
    try:
        check_pose_counts(plan, identify.holdout_fraction)
    except IdentificationError as err:
        raise ConfigError(f"--seats/--poses-per-seat/--holdout: {err}") from None


def plan_session(
    journal_path: str | Path,
    capture: CaptureSettings,
    profile: ArmProfile,
    *,
    new_session: bool = False,
    reidentify: bool = False,
    verification: bool = False,
) -> SessionPlan:
    """Decide, once and before any capture (before a simulator starts or a screen opens), what
    the run does with its journal: ``calibrate``, ``tui``, ``acquire`` and ``verify`` decide
    here alike. An unfinished session is resumed; a finished one needs ``new_session`` (a new
    session: the journal is archived beside it when the capture begins) or, for a
    calibration, ``reidentify`` (its poses identified again). Nothing is moved here; the jobs
    take the plan as their ``journal_path`` and carry it out.

    :raises ConfigError: a finished session and neither option (naming them; a verification's
        journal names ``--new-session`` only), both options, ``reidentify`` of an unfinished
        session or another arm's.
    :raises DataFileError: no journal to identify again, or a malformed one.
    """
    return journal_plan(
        journal_path,
        capture,
        profile.name,
        new_session=new_session,
        reidentify=reidentify,
        verification=verification,
    )


def planned(
    journal_path: str | Path | SessionPlan,
    capture: CaptureSettings,
    profile: ArmProfile,
    *,
    verification: bool = False,
) -> SessionPlan:
    """``journal_path``'s plan: itself when it is one, else the journal there resumed (or the
    first session started; a finished one refused)."""
    if isinstance(journal_path, SessionPlan):
        return journal_path
    return plan_session(journal_path, capture, profile, verification=verification)


def session_of(journal: Journal, *, reidentified: bool) -> str:
    """How a calibration's poses came, as its record says: ``reidentified`` (a finished
    session's poses identified again: the same data hash as before), ``resumed`` (the capture
    went on from a journal that had poses) or ``new``."""
    if reidentified:
        return "reidentified"
    return "resumed" if journal.resumed else "new"


def default_journal(parameter_file: str | Path) -> str:
    """``params.toml`` -> ``params.journal.json``, next to it: the calibration's journal."""
    return str(Path(parameter_file).with_suffix(".journal.json"))


@dataclass
class Acquired:
    """What an acquisition left: the journal, how the run ended, the encoders' serials and,
    for a simulated arm, its truth."""

    journal: Journal
    result: RunResult
    #: Serial numbers the driver read at connect (None per joint that did not say), or None.
    encoder_serials: tuple[int | None, ...] | None
    truth: np.ndarray | None = None
    #: What the guide has to say at the end (the predicted accuracy reached, ...).
    guidance_summary: list[str] = field(default_factory=list)

    @property
    def data(self) -> PoseData:
        return self.journal.pose_data()

    @property
    def counts(self) -> dict[str, int]:
        """Poses captured in each seat, in the order of the settings' seats."""
        seats = [p.seat for p in self.journal.poses]
        return {seat: seats.count(seat) for seat in self.journal.settings.seats}


class Acquisition:
    """One capture set up: the journal opened (``journal_path``'s :class:`SessionPlan` carried
    out: a path's journal resumed when it exists, a new session's predecessor archived now), the
    machine holding its poses, the runner ready for a UI's requests (:attr:`runner`:
    ``confirm_seat``, ``undo_last``, ...); :meth:`run` captures. What runs threads (the
    guide's forecasts, the operators' listeners) lives only inside :meth:`run`.

    ``job`` (:class:`JobContext`): its ``cancel`` ends the capture when set (the runner's
    ``stop`` sets it too), its ``listeners`` get the runner's progress callbacks
    (``(snapshot, capture events)``, on the runner's thread) besides its events; ``guidance``
    with ``settings.max_poses`` adds the accuracy forecast, the seat advice and
    ``guidance.target_um``'s stop rule to the coverage prompts.

    :raises ConfigError, DataFileError: the journal belongs to another session or is malformed.
    """

    def __init__(
        self,
        source: Source,
        profile: ArmProfile,
        settings: CaptureSettings,
        journal_path: str | Path | SessionPlan,
        *,
        display_params: np.ndarray | None = None,
        guidance: GuidanceSettings | None = None,
        job: JobContext | None = None,
    ) -> None:
        job = job or JobContext()
        self.source = source
        self.profile = profile
        self.settings = settings
        plan = planned(journal_path, settings, profile)
        self.journal_path = plan.path
        self.emitter = job.emitter
        self.guidance = guidance or GuidanceSettings()
        self.listeners = tuple(job.listeners)
        self.journal = plan.open(settings, profile.name, source.description)
        tell_session(self.emitter, self.journal, "resumed" if self.journal.resumed else "new")
        self.machine = CaptureMachine(
            settings,
            profile.nominal,
            display_params=display_params,
            poses=self.journal.poses,
            duplicates=len(self.journal.duplicates),
        )
        #: The guide while :meth:`run` runs (its latest forecast, the poses needed), else None.
        self.guide: Guide | None = None
        #: Serial numbers the driver read at the latest open (None: it did not say).
        self.encoder_serials: tuple[int | None, ...] | None = None
        self._callbacks: list[ProgressCallback] = []
        self.runner = AcquisitionRunner(
            self._open,
            self.machine,
            self.journal,
            progress=self._progress,
            stop=job.cancel,
            answer_timeout_s=source.answer_timeout_s,
            give_up_s=source.give_up_s,
        )

    def _open(self) -> EncoderSource:
        encoders = self.source.open()
        found = getattr(encoders, "serial_numbers", None)
        self.encoder_serials = None if found is None else tuple(found)
        if found is not None:  # kept with the run: a calibration from the journal names them
            try:
                self.journal.check_encoders(found)  # a resume on another arm's encoders
            except ConfigError:
                encoders.close()
                raise
            self.journal.runs[-1]["encoder_serials"] = list(found)
        return encoders

    def _progress(self, snapshot: Progress, events: Sequence[CaptureEvent]) -> None:
        for callback in self._callbacks:
            callback(snapshot, events)

    def run(self) -> Acquired:
        """Capture until every seat is full (or the guide's target is reached), or cancelled.

        :raises NoAnswerError: the encoders gave no good sample within the source's
            ``answer_timeout_s`` of the open: the message names them and what to check.
        :raises DriverError: a source without ``answer_timeout_s`` cannot be opened at the
            start (nothing changed: a caller may run again).
        :raises KeyboardInterrupt: Ctrl-C, again, once the journal is saved and
            ``acquisition_end`` told.
        """
        forecast = None
        if self.settings.max_poses is not None:  # open-ended: forecasts, off the readers' GIL
            forecast = ProcessForecast(self.profile, self.guidance.lengths)
        guide = self.guide = Guide(self.guidance, forecast)
        instructed = [InstructionListener(tell) for tell in self.source.operators]
        self._callbacks = [CaptureEvents(self.emitter), *instructed, *self.listeners]
        self.runner.guide = guide
        try:
            result = self.runner.run()
        except NoAnswerError as err:
            raise self.source.never_answered(err) from err
        finally:
            guide.close()
            if forecast is not None:
                forecast.close()
            for listener in instructed:
                listener.close()
            self._callbacks = []
        if guide.updates:
            self.journal.runs[-1]["guidance"] = guide.to_dict()
            self.journal.save()
        self.emitter.emit(
            "acquisition_end",
            complete=result.complete,
            interrupted=result.interrupted,
            poses=result.poses,
            counts=self.machine.counts(),
            duplicates=result.duplicates,
            faults=result.faults,
            reopened=result.reopened,
            journal=str(self.journal_path),
        )
        if result.interrupted:
            raise KeyboardInterrupt
        return Acquired(
            self.journal, result, self.encoder_serials, self.source.truth, guide.summary_lines()
        )


def tell_session(emitter: Emitter, journal: Journal, state: str) -> None:
    """The ``session`` event: a ``new`` session, one ``resumed`` or ``reidentified``."""
    message = journal.session_message()
    if state == "reidentified":
        message = f"identifying again the session of {journal.started_utc}: {journal.summary()}"
    emitter.emit(
        "session",
        state=state,
        started_utc=journal.started_utc,
        poses=len(journal.poses),
        journal=str(journal.path),
        message=message,
    )


def reacquired(plan: SessionPlan, emitter: Emitter, truth: np.ndarray | None) -> Acquired:
    """The poses of the finished session a ``"reidentify"`` plan found
    (:func:`plan_session`), as they were captured, to identify them again."""
    journal = plan.found
    assert plan.action == "reidentify" and journal is not None, plan
    tell_session(emitter, journal, "reidentified")
    result = RunResult(
        complete=True,
        interrupted=False,
        poses=len(journal.poses),
        duplicates=len(journal.duplicates),
        faults=sum(journal.fault_counts.values()),
        reopened=0,
    )
    return Acquired(journal, result, journal.encoder_serials(), truth)


def acquire(
    source: Source,
    profile: ArmProfile,
    settings: CaptureSettings,
    journal_path: str | Path | SessionPlan,
    *,
    display_params: np.ndarray | None = None,
    guidance: GuidanceSettings | None = None,
    job: JobContext | None = None,
) -> Acquired:
    """Capture poses until every seat is full, the target is reached, ``job.cancel`` is set or
    Ctrl-C (:class:`Acquisition`; ``job.controls(runner)`` is called before the run starts, for
    a UI to attach the operator's seat confirmations and stop button).

    :raises NoAnswerError: the encoders never answered (the source's ``answer_timeout_s``).
    :raises ConfigError, DataFileError: the journal belongs to another session or is malformed.
    :raises KeyboardInterrupt: Ctrl-C, once the journal is saved: nothing may go on from
        partial data.
    """
    job = job or JobContext()
    acquisition = Acquisition(
        source,
        profile,
        settings,
        journal_path,
        display_params=display_params,
        guidance=guidance,
        job=job,
    )
    if job.controls is not None:
        job.controls(acquisition.runner)
    return acquisition.run()
