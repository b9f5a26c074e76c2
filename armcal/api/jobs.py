"""The jobs as single calls: calibrate, solve, verify, and the records' history and comparison.

Each returns an object with the figures (no text to parse) and raises the project's exceptions;
the commands of the same names parse their options, call these and print what they return.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.guidance import GuidanceSettings
from armcal.acquisition.journal import SessionPlan
from armcal.acquisition.verification import (
    VerificationOutcome,
    check_plan,
    parameters_for,
    record,
    verify_parameters,
)
from armcal.api.capture import (
    Acquired,
    acquire,
    check_capture_plan,
    default_journal,
    planned,
    reacquired,
    session_of,
)
from armcal.api.context import JobContext
from armcal.api.finish import (
    CheckedOutputs,
    Finished,
    Outputs,
    check_outputs,
    finish,
    finish_verification,
)
from armcal.api.identification import identify
from armcal.api.recorded import objective_mm
from armcal.api.result import CalibrationResult
from armcal.api.sources import Source
from armcal.api.verdict import Tolerances, Verdict
from armcal.base.errors import Cancelled, ConfigError
from armcal.calib.identify import Identification, IdentifySettings
from armcal.calib.paramfile import ParameterFile
from armcal.calib.plausibility import check_references
from armcal.calib.posedata import PoseData
from armcal.calib.posefile import read_poses
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference


class _Judged:
    """A job's judged identification, read through its :class:`CalibrationResult`."""

    result: CalibrationResult

    @property
    def identification(self) -> Identification:
        return self.result.identification

    @property
    def verdict(self) -> Verdict:
        """Pass or fail against the tolerances (the same in the report and the record)."""
        return self.result.verdict


@dataclass(frozen=True)
class Solved(_Judged):
    """An identification from poses at hand, judged, and what was written of it (None:
    nothing)."""

    data: PoseData
    result: CalibrationResult
    finished: Finished | None


@dataclass(frozen=True)
class Calibration(_Judged):
    """A calibration: the capture, its poses, the judged identification, what was written."""

    acquired: Acquired
    data: PoseData
    result: CalibrationResult
    finished: Finished

    @property
    def truth_f_mm(self) -> float | None:
        """F of a simulated arm's true parameters on the poses (the noise floor), else None."""
        truth = self.acquired.truth
        return None if truth is None else objective_mm(truth, self.data)

    @property
    def identified_f_mm(self) -> float:
        """F of the identified parameters on every captured pose."""
        return objective_mm(self.identification.parameters, self.data)


def solve(
    poses: PoseData | str | Path,
    profile: ArmProfile,
    *,
    lengths: tuple[LengthReference, ...] = (),
    settings: IdentifySettings | None = None,
    outputs: CheckedOutputs | None = None,
    tolerances: Tolerances | None = None,
    job: JobContext | None = None,
) -> Solved:
    """Identify from a pose file (or poses) and judge the result (``tolerances``, default
    :meth:`Tolerances.of` the profile); with ``outputs``, write, report and record. ``job``:
    its events, its cancel and the identification's ``stages`` listener.

    :raises DataFileError: the pose file is malformed.
    :raises IdentificationError, ConfigError, Cancelled: as :func:`identify`.
    """
    data = _poses_of(poses)
    result = identify(data, profile, lengths=lengths, settings=settings, job=job)
    judged = CalibrationResult.judged(result, tolerances or Tolerances.of(profile))
    finished = None
    if outputs is not None:
        finished = finish(judged, data, profile, outputs, lengths=lengths, job=job)
    return Solved(data, judged, finished)


def calibrate(
    source: Source | None,
    profile: ArmProfile,
    capture: CaptureSettings,
    outputs: CheckedOutputs,
    *,
    journal_path: str | Path | SessionPlan | None = None,
    lengths: tuple[LengthReference, ...] = (),
    settings: IdentifySettings | None = None,
    target_um: float | None = None,
    tolerances: Tolerances | None = None,
    poses_out: str | Path | None = None,
    job: JobContext | None = None,
) -> Calibration:
    """The whole job: check the plan, capture (guided to ``target_um`` when given, else until
    every seat is full), identify, judge (``tolerances``: :func:`armcal.api.verdict.judge`),
    write the parameter file and the report, record it.

    ``journal_path`` None: next to the parameter file (:func:`default_journal`); a journal of
    an interrupted run is continued, a finished one refused. A :class:`SessionPlan` made by
    :func:`plan_session` instead decides it: a new session (the old journal archived as the
    capture begins) or the finished one's poses identified again (nothing captured, ``source``
    not used: the record says ``reidentified``). ``poses_out``: also the pose file of the
    capture. ``job`` (:class:`JobContext`): the events, the cancel, the capture's ``controls``
    and ``listeners`` (a screen's keys and progress), the identification's ``stages``.

    :raises ConfigError: a plan the identification would refuse, before any capture.
    :raises Cancelled: ``job.cancel`` was set: the journal keeps the poses, nothing is
        identified.
    :raises KeyboardInterrupt: Ctrl-C, once the journal is saved.
    :raises DriverError, IdentificationError, OutputError: as the steps raise them.
    """
    settings = settings or IdentifySettings()
    job = job or JobContext()
    check_capture_plan(capture, settings)
    plan = planned(_calibration_journal(journal_path, outputs), capture, profile)
    acquired = _calibration_capture(source, profile, capture, plan, target_um, lengths, job)
    outputs = _as_captured(outputs, acquired)
    data = acquired.data
    session = session_of(acquired.journal, reidentified=plan.action == "reidentify")
    if poses_out is not None:
        acquired.journal.export_poses(poses_out)
    solved = solve(
        data, profile, lengths=lengths, settings=settings, tolerances=tolerances, job=job
    )
    finished = finish(
        solved.result,
        data,
        profile,
        outputs,
        lengths=lengths,
        journal_path=plan.path,
        encoder_serials=acquired.encoder_serials,
        session=session,
        job=job,
    )
    return Calibration(acquired, data, solved.result, finished)


def _poses_of(poses: PoseData | str | Path) -> PoseData:
    """The poses given, or read from the pose file named."""
    return read_poses(poses) if isinstance(poses, str | Path) else poses


def _calibration_journal(
    journal_path: str | Path | SessionPlan | None, outputs: CheckedOutputs
) -> str | Path | SessionPlan:
    """The journal (or plan) given, else the journal next to the parameter file.

    :raises ConfigError: neither a journal nor a parameter file to put it beside.
    """
    if journal_path is not None:
        return journal_path
    if outputs.outputs.parameter_file is None:
        raise ConfigError("a calibration needs a parameter file or a journal to write")
    return default_journal(outputs.outputs.parameter_file)


def _calibration_capture(
    source: Source | None,
    profile: ArmProfile,
    capture: CaptureSettings,
    plan: SessionPlan,
    target_um: float | None,
    lengths: tuple[LengthReference, ...],
    job: JobContext,
) -> Acquired:
    """The plan carried out: a finished session's poses read again (``reidentify``), else a
    capture from ``source`` guided to ``target_um``.

    :raises ConfigError: a capture without a source.
    :raises Cancelled: the capture was cancelled.
    """
    if plan.action == "reidentify":
        truth = None if source is None else source.truth
        return _complete(reacquired(plan, job.emitter, truth), plan, "nothing identified")
    if source is None:
        raise ConfigError("a capture needs a source of encoders")
    guidance = GuidanceSettings(target_um=target_um, lengths=lengths)
    acquired = acquire(source, profile, capture, plan, guidance=guidance, job=job)
    return _complete(acquired, plan, "nothing identified")


def _complete(acquired: Acquired, plan: SessionPlan, undone: str) -> Acquired:
    """The capture, if it ran to its end: a cancelled one stops the job, its poses kept.

    :raises Cancelled: naming the journal and what is ``undone``.
    """
    if not acquired.result.complete:
        raise Cancelled(f"capture cancelled: {plan.path} keeps its poses; {undone}")
    return acquired


def _as_captured(outputs: CheckedOutputs, acquired: Acquired | None) -> CheckedOutputs:
    """The outputs, marked simulated when the poses came from a simulated arm (the
    certificate of a simulated arm says so on every page)."""
    if acquired is None or acquired.truth is None:
        return outputs
    return outputs.but(simulated=True)


@dataclass(frozen=True)
class Verified:
    """A verification: the verdict and figures, what was written and recorded, the capture."""

    outcome: VerificationOutcome
    finished: Finished
    acquired: Acquired | None = None

    @property
    def passed(self) -> bool:
        return self.outcome.verification.passed


def default_verify_journal(params: str | Path) -> str:
    """``params.toml`` -> ``params.verify.json``, next to it."""
    return str(Path(params).with_suffix(".verify.json"))


def check_verification_plan(
    capture: CaptureSettings, lengths: tuple[LengthReference, ...] = ()
) -> None:
    """Refuse, before any capture (before a simulator starts), a verification plan whose
    figures could not be computed: too few poses per seat, a bar naming a seat not captured.

    :raises ConfigError: naming what is wrong.
    """
    check_plan(capture.seats, capture.poses_per_seat, lengths)


def verify(
    params: str | Path,
    profile: ArmProfile,
    *,
    poses: PoseData | str | Path | None = None,
    source: Source | None = None,
    capture: CaptureSettings | None = None,
    journal_path: str | Path | SessionPlan | None = None,
    lengths: tuple[LengthReference, ...] = (),
    tolerances: Tolerances | None = None,
    fit_journal: str | Path | None = None,
    outputs: CheckedOutputs | None = None,
    job: JobContext | None = None,
) -> Verified:
    """Judge the parameter file ``params`` on poses in verification seats the fit did not use:
    ``poses`` (a pose file or poses), or a capture of ``capture``'s seats from ``source`` into
    ``journal_path`` (default ``params.verify.json``). With the fit's journal (``fit_journal``,
    default the calibration journal next to ``params`` when there) a verification seat on a fit
    seat is warned of. Judged against ``tolerances`` (default :meth:`Tolerances.of` the
    profile); the outcome is reported and recorded (``outputs``, default: the report next to
    ``params``). A finished verification journal is refused, unless ``journal_path`` is a plan
    for a new session (:func:`plan_session` with ``verification``).
    ``job`` as :func:`calibrate`'s (its events, cancel, a screen's keys and progress).

    :raises ConfigError: another arm's parameter file, a plan that cannot be judged, a source
        and poses both or neither, the very poses the parameters were fitted from.
    :raises IdentificationError: a length reference no arm could show (bad input).
    :raises Cancelled: ``job.cancel`` was set during the capture.
    """
    job = job or JobContext()
    parameter_file = parameters_for(params, profile)
    if outputs is None:  # checked before the work, as a face checks its own
        outputs = _beside_parameters(params, job)
    if fit_journal is None and Path(default_journal(params)).exists():
        fit_journal = default_journal(params)
    if (poses is None) == (source is None):
        raise ConfigError("a verification reads its poses from a file or captures them: one")
    acquired = None
    if poses is not None:
        data = _poses_of(poses)
    else:
        assert source is not None
        acquired = _verification_capture(
            source, params, profile, capture, journal_path, lengths, parameter_file, job
        )
        data = acquired.data
    _check_independent(data, params, parameter_file, profile, lengths)
    outputs = _as_captured(outputs, acquired)
    outcome = _judge(params, parameter_file, data, profile, lengths, tolerances, fit_journal)
    finished = _write_verification(outcome, parameter_file, data, profile, outputs, acquired, job)
    return Verified(outcome, finished, acquired)


def _beside_parameters(params: str | Path, job: JobContext) -> CheckedOutputs:
    """The default outputs of a verification (the report next to ``params``), checked, and
    the check's warning emitted."""
    outputs = check_outputs(Outputs(params))
    if outputs.warning:
        job.emitter.emit("warning", message=outputs.warning)
    return outputs


def _verification_capture(
    source: Source,
    params: str | Path,
    profile: ArmProfile,
    capture: CaptureSettings | None,
    journal_path: str | Path | SessionPlan | None,
    lengths: tuple[LengthReference, ...],
    parameter_file: ParameterFile,
    job: JobContext,
) -> Acquired:
    """The verification seats (``capture``, default V1 and V2 of 10 poses) captured into
    ``journal_path`` (default next to ``params``), the arm shown by the parameters verified.

    :raises ConfigError: a plan whose figures could not be computed, before any capture.
    :raises Cancelled: the capture was cancelled.
    """
    capture = capture or CaptureSettings(seats=("V1", "V2"), poses_per_seat=10)
    check_verification_plan(capture, lengths)
    plan = planned(
        journal_path or default_verify_journal(params), capture, profile, verification=True
    )
    acquired = acquire(
        source,
        profile,
        capture,
        plan,
        display_params=parameter_file.parameters,
        job=job,
    )
    return _complete(acquired, plan, "nothing judged")


def _check_independent(
    data: PoseData,
    params: str | Path,
    parameter_file: ParameterFile,
    profile: ArmProfile,
    lengths: tuple[LengthReference, ...],
) -> None:
    """The poses can judge the parameters: not the very poses they were fitted from, and no
    bar no arm could show (bad input, not a failed arm).

    :raises ConfigError: the fit's own poses.
    :raises IdentificationError: a length reference no arm could show.
    """
    if data.digest() == parameter_file.identification.get("data_sha256"):
        raise ConfigError(
            f"not independent: these are the very poses {params} was fitted from (the same "
            "data sha256), so they cannot verify it; verify with poses captured apart from the "
            "calibration, in other seats"
        )
    check_references(data, profile, lengths)


def _judge(
    params: str | Path,
    parameter_file: ParameterFile,
    data: PoseData,
    profile: ArmProfile,
    lengths: tuple[LengthReference, ...],
    tolerances: Tolerances | None,
    fit_journal: str | Path | None,
) -> VerificationOutcome:
    """The parameters judged on the poses against ``tolerances`` (default
    :meth:`Tolerances.of` the profile)."""
    tolerances = tolerances or Tolerances.of(profile)
    return verify_parameters(
        params,
        parameter_file,
        data,
        lengths,
        tol_point_mm=tolerances.point_mm,
        tol_length_mm=tolerances.length_mm,
        fit_journal=fit_journal,
    )


def _write_verification(
    outcome: VerificationOutcome,
    parameter_file: ParameterFile,
    data: PoseData,
    profile: ArmProfile,
    outputs: CheckedOutputs,
    acquired: Acquired | None,
    job: JobContext,
) -> Finished:
    """The outcome kept in the capture's journal (if captured), then reported and recorded."""
    if acquired is not None:
        record(acquired.journal, outcome)
    return finish_verification(
        outcome.verification.to_dict(),
        parameter_file.parameters,
        data,
        profile,
        outputs,
        journal_path=None if acquired is None else acquired.journal.path,
        encoder_serials=None if acquired is None else acquired.encoder_serials,
        job=job,
    )
