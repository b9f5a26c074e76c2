"""Writing a job's results: the parameter file, the report, the record, and the ``result`` event.

:func:`finish` writes and records a calibration (its record built by :func:`record_from`),
:func:`finish_verification` a verification;
:class:`Outputs` says where; :func:`check_outputs` checks them before the work and returns the
:class:`CheckedOutputs` that both take (no job finishes unchecked); :class:`Finished` says what
was written.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from armcal import __version__
from armcal.api.context import JobContext
from armcal.api.result import CalibrationResult
from armcal.api.verdict import Verdict
from armcal.base import clock, termination
from armcal.base.atomicfile import atomic_write_all
from armcal.base.clock import utc_now
from armcal.base.errors import (
    ArmcalError,
    Cancelled,
    ConfigError,
    OutputError,
    SecondaryOutputError,
)
from armcal.base.freespace import RECORD_BYTES, REPORT_BYTES, check_free_space
from armcal.calib.objective import objective
from armcal.calib.paramfile import parameter_bytes
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference
from armcal.change import Comparison, compare
from armcal.records import Location, Record, Records, check_writable, locate


@dataclass(frozen=True)
class Outputs:
    """Where a job's results go, and what its report says besides the figures.

    ``report_dir`` None: a folder of its own in ``params.reports/`` next to the parameter file,
    ``params.report`` linking to the latest (:mod:`armcal.report.writer`); ``db`` None:
    ``$ARMCAL_DB`` or :func:`armcal.records.default_path`. ``references`` names each length
    standard (``{"A-B": {"identity": ..., "certificate": ..., "uncertainty_um": ...}}``);
    ``simulated``: the poses came from the simulator (the certificate says so on every page).
    """

    parameter_file: str | Path | None
    report_dir: str | Path | None = None
    db: str | Path | None = None
    record: bool = True
    operator: str | None = None
    temperature_c: float | None = None
    references: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    simulated: bool = False
    #: Days to the next reverification: recorded as the record's ``due_utc`` (docs/iso10360.md).
    interval_days: int | None = None
    #: A failing result may replace a passing parameter file (``--write-failed``); else it is
    #: written beside it (:func:`failed_beside`).
    write_failed: bool = False

    def report_link(self, kind: str) -> Path | None:
        """The link to the latest report (None: ``report_dir`` given, or no parameter file)."""
        from armcal.report.writer import default_link

        if self.report_dir is not None or self.parameter_file is None:
            return None
        return default_link(self.parameter_file, kind)


@dataclass
class Finished:
    """What :func:`finish` wrote and found."""

    #: The report's one line on the result (the record's ``verdict`` text): ``calibrated: F
    #: ... -> ...; validated on ...``, or the verification's.
    headline: str
    parameter_file: Path | None
    report_files: list[Path] = field(default_factory=list)
    record_id: int | None = None
    #: Against the arm's previous calibration (None: none recorded).
    change: Comparison | None = None
    #: The previous parameter file, kept as ``<name>.bak`` (None: there was none).
    parameter_backup: Path | None = None
    kind: str = "calibration"
    #: A calibration's pass or fail (:func:`armcal.api.verdict.judge`); None for a verification.
    verdict: Verdict | None = None
    #: The parameter file that was kept, when the result was not written over it (a failing
    #: result beside a passing file, or the technician kept it).
    kept: Path | None = None

    def lines(self) -> list[str]:
        """Any parameter file kept, the report, the record and any change of the arm, for a
        summary."""
        lines = []
        if self.kept is not None:
            written = "" if self.parameter_file is None else f"; wrote {self.parameter_file}"
            lines.append(f"kept {self.kept} as it was{written}")
        if self.report_files:
            lines.append(f"report {self.report_files[-1]}")
        if self.record_id is not None:
            lines.append(f"recorded as {self.kind} {self.record_id}")
        if self.change is not None:
            lines.append(self.change.message())
        return lines

    def to_dict(self) -> dict[str, Any]:
        judged = {} if self.verdict is None else self.verdict.to_dict()
        return judged | {
            "verdict": self.headline,
            "parameter_file": None if self.parameter_file is None else str(self.parameter_file),
            "report": [str(p) for p in self.report_files],
            "record": self.record_id,
            "change": None if self.change is None else self.change.to_dict(),
            "kept": None if self.kept is None else str(self.kept),
        }


def failed_beside(path: str | Path) -> Path:
    """Where a failing result goes when it must not replace ``path``: ``params.failed.toml``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.failed{path.suffix}")


def passing_file(path: str | Path, outputs: Outputs) -> bool:
    """``path`` is a parameter file not known to have failed: its calibration's record passed,
    or no record of it is found (an unknown file is kept, as a passing one would be)."""
    sha = _sha256(path)
    if sha is None:
        return False
    found = _calibration_of(sha, outputs)
    return found is None or found.passed is not False


@dataclass(frozen=True)
class CheckedOutputs:
    """:class:`Outputs` that passed :func:`check_outputs`: what :func:`finish` and
    :func:`finish_verification` take, so a job cannot finish unchecked. ``warning``: the
    check's (``not recorded: ...; pass --db``), for the face to show."""

    outputs: Outputs
    warning: str | None = None

    def but(
        self, *, simulated: bool | None = None, write_failed: bool | None = None
    ) -> CheckedOutputs:
        """The same places, with what the report says (``simulated``) or the write policy
        (``write_failed``) changed: neither is part of the check."""
        outputs = self.outputs
        return replace(
            self,
            outputs=replace(
                outputs,
                simulated=outputs.simulated if simulated is None else simulated,
                write_failed=outputs.write_failed if write_failed is None else write_failed,
            ),
        )


def check_outputs(outputs: Outputs) -> CheckedOutputs:
    """Before the work: can the report be written and the job recorded? Returns the outputs to
    use (:class:`CheckedOutputs`) with a warning.

    The default records database that cannot be written is a warning (``not recorded: ...;
    pass --db``) and the job goes on unrecorded; a database the user named (``--db``,
    ``$ARMCAL_DB``) that cannot be written is refused.

    :raises ConfigError: the named database is refused (unknown scheme, no such folder, ...).
    :raises OutputError: the report folder cannot be made, or already holds a report.
    """
    _check_places(outputs, "calibration", "verification")
    report = outputs.report_dir or outputs.parameter_file
    if report is not None:
        check_free_space(report, REPORT_BYTES, "the report")
    if not outputs.record:
        return CheckedOutputs(outputs)
    location = locate(outputs.db)
    try:
        check_writable(location)  # nothing made: a job refused later leaves no database
        if location.path is not None:
            check_free_space(location.path, RECORD_BYTES, f"the records database {location}")
    except (ConfigError, OutputError) as err:
        if location.explicit:
            raise
        return CheckedOutputs(replace(outputs, record=False), f"not recorded: {err}; pass --db")
    return CheckedOutputs(outputs)


def _sha256(path: str | Path | None) -> str | None:
    if path is None or not Path(path).exists():
        return None
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _absolute(path: str | Path | None) -> str | None:
    return None if path is None else str(Path(path).absolute())


def _named_file(outputs: Outputs) -> Path | None:
    """The parameter file named in ``outputs``, absolute (None: none named)."""
    return None if outputs.parameter_file is None else Path(outputs.parameter_file).absolute()


def _calibration_of(sha: str | None, outputs: Outputs) -> Record | None:
    """The recorded calibration that wrote a parameter file of hash ``sha`` (None: none
    found, no file, or nothing recorded)."""
    if not (outputs.record and sha):
        return None
    with Records(outputs.db, create=False) as records:  # made at the commit
        return records.calibration_of(sha)


def _header(
    profile: ArmProfile,
    serials: Sequence[int | None] | None,
    outputs: Outputs,
    date_utc: str,
):
    from armcal.report.content import Header

    return Header(
        profile.name,
        profile.source,
        None if serials is None else tuple(serials),
        outputs.operator,
        date_utc,
        simulated=outputs.simulated,
        temperature_c=outputs.temperature_c,
    )


def _length_standards(
    certified_mm: Mapping[str, float], references: Mapping[str, Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """Each bar's name and certified length, with its identity, certificate and uncertainty
    where ``references`` names them (the report's ``length_standards``)."""
    return [
        {
            "name": name,
            "certified_mm": float(mm),
            "identity": references.get(name, {}).get("identity"),
            "certificate": references.get(name, {}).get("certificate"),
            "uncertainty_um": references.get(name, {}).get("uncertainty_um"),
        }
        for name, mm in certified_mm.items()
    ]


def _check_places(outputs: Outputs, *kinds: str) -> None:
    """The parameter file, the report folder and the records database are distinct places, and
    the report folder of each of ``kinds`` can be made."""
    _check_distinct(outputs, locate(outputs.db) if outputs.record else None)
    for kind in kinds:
        _check_report_place(outputs, kind)


def _check_report_place(outputs: Outputs, kind: str) -> None:
    """A report folder that cannot be made, or a named one that already holds a report, stops
    the job before any file is written."""
    from armcal.report.writer import check_folder, check_link

    link = outputs.report_link(kind)
    if link is not None:
        check_link(link)
    elif outputs.report_dir is not None:
        check_folder(outputs.report_dir)
        folder = Path(outputs.report_dir)
        if folder.is_dir() and any(folder.iterdir()):  # the input's own folder was taken
            raise OutputError(
                f"report folder {outputs.report_dir} is not empty: --report takes a new or "
                "empty folder (leave it out for a folder of its own per report)"
            )


def _check_distinct(outputs: Outputs, location: Location | None) -> None:
    """The parameter file, the report folder and the records database are three places: one
    inside or the same as another would be replaced by it (``--out rec.sqlite --db rec.sqlite``
    replaced the database with TOML).

    :raises OutputError: naming the two.
    """
    places = {
        "the parameter file": outputs.parameter_file,
        "the records database": None if location is None else location.path,
    }
    paper, db = (None if p is None else Path(os.path.realpath(p)) for p in places.values())
    if paper is not None and paper == db:
        raise OutputError(
            f"{outputs.parameter_file} is both the parameter file and the records database "
            "(--db): give them different names"
        )
    if outputs.report_dir is None:
        return
    folder = Path(os.path.realpath(outputs.report_dir))
    for what, path in places.items():
        other = None if path is None else Path(os.path.realpath(path))
        if other is not None and (
            other == folder or folder in other.parents or other in folder.parents
        ):
            raise OutputError(
                f"report folder {outputs.report_dir}: it would hold or replace {what} {path}; "
                "give --report another folder"
            )


def _check_folder_still_there(outputs: Outputs) -> None:
    """The parameter file's folder, checked to exist before the work, still does: a working
    folder renamed or removed mid-run was made again by the report's folders, and the job wrote
    everything there (its lock left in the moved folder).

    :raises OutputError: nothing written.
    """
    if outputs.parameter_file is None:
        return
    folder = Path(outputs.parameter_file).absolute().parent
    if not folder.is_dir():
        raise OutputError(
            f"the folder {folder} of {outputs.parameter_file} was moved or removed during the "
            "run: nothing written; run again where the files are"
        )


def _commit(
    doc: dict[str, Any],
    record: Record,
    outputs: Outputs,
    parameter: tuple[Path, bytes] | None = None,
) -> tuple[list[Path], int | None, Path | None]:
    """Render the report in memory, then commit every output together, Ctrl-C and SIGTERM
    held back throughout: the parameter file and the report's files (all new content on disk
    before the first rename), then the report link, then the record. A signal while rendering,
    or a failure before the renames, leaves every old file (the report's new folder removed);
    a failure after them is a :class:`SecondaryOutputError` (exit 4) saying what is written and
    what is not. Returns the report's files, the record's id and the parameter file's backup."""
    from armcal.report import writer  # matplotlib: only when a report is written

    if outputs.interval_days is not None:  # when the next reverification is due
        due = clock.due_after(record.recorded_utc, outputs.interval_days)
        record = replace(record, figures={**record.figures, "due_utc": due})
    link = outputs.report_link(record.kind)
    stamp = record.recorded_utc.replace("-", "").replace(":", "")
    name, folder, made = f"{stamp}-{record.kind}", None, []
    written: tuple[list[Path], int | None, Path | None] | None = None
    _check_folder_still_there(outputs)
    try:
        if link is not None:
            made = writer.missing_folders(writer.reports_folder(link))
            folder = writer.new_folder(writer.reports_folder(link), name)  # reserves the name
            made.append(folder)
            name = folder.name  # "-2" when another report of this second took the name
        elif outputs.report_dir is not None:
            folder = Path(outputs.report_dir).absolute()
            made = writer.missing_folders(folder)
            writer.make_folder(folder)
        certificate = f"{record.arm}-{name}"
        doc["header"]["certificate"] = certificate
        files = {**record.files, "report": None if folder is None else str(folder.resolve())}
        doc["files"] = {**doc["files"], **files}
        done = replace(
            record, files=files, verdict=doc["header"]["verdict"], certificate=certificate
        )
        with termination.signals_held() as held:
            rendered = writer.render_report(doc) if folder is not None else []
            if termination.received():  # a SIGTERM whose exception a __del__ swallowed
                raise termination.Terminated()
            if not held:  # else delivered at the block's end, before anything is written
                report = [] if folder is None else [(folder / n, b, False) for n, b in rendered]
                written = _write_all(outputs, done, parameter, report, link)
    except BaseException:
        if written is None:
            writer.remove_folders(made)
        raise
    if written is None:  # a signal's handler that did not end the job
        writer.remove_folders(made)
        raise Cancelled("interrupted before the outputs were written: nothing written")
    return written


def _write_all(
    outputs: Outputs,
    record: Record,
    parameter: tuple[Path, bytes] | None,
    report: list[tuple[Path, bytes, bool]],
    link: Path | None,
) -> tuple[list[Path], int | None, Path | None]:
    """:func:`_commit`'s writes, in its order."""
    from armcal.report import writer

    first = [] if parameter is None else [(parameter[0], parameter[1], True)]
    backups = atomic_write_all(first + report)
    backup = backups[0] if parameter is not None else None
    record_id = None
    try:
        if link is not None and report:
            writer.point_link(link, report[0][0].parent)
        if outputs.record:
            with Records(outputs.db) as records:
                record_id = records.add(record)
    except (ArmcalError, OSError) as err:
        if not backups:  # nothing written before it: an error of its own
            raise
        primary = str(parameter[0]) if parameter is not None else f"report {report[0][0].parent}"
        kept = f" (the previous one is {backup})" if backup is not None else ""
        raise SecondaryOutputError(
            f"{primary} is written{kept}, but not everything after it: {err}"
        ) from err
    return [path for path, _, _ in report], record_id, backup


def record_from(
    result: CalibrationResult,
    poses: PoseData,
    profile: ArmProfile,
    outputs: Outputs,
    *,
    parameter_file: Path | None,
    journal_path: str | Path | None = None,
    encoder_serials: tuple[int | None, ...] | None = None,
    session: str | None = None,
    recorded_utc: str,
) -> Record:
    """The record of a calibration, read from its result: the identified parameters, their
    figures and the verdict, with the poses the fit used (``poses``), where the parameter file
    went (None: not written) and how the poses came (``session``)."""
    from armcal.report.content import calibration_verdict

    identification, verdict = result.identification, result.verdict
    return Record(
        kind="calibration",
        parameters=identification.parameters,
        std=dict(identification.precision.std),
        held=list(identification.held),
        objective_mm=identification.written["after"].objective_mm,
        data_sha256=identification.data_sha256,
        verdict=calibration_verdict(identification),
        figures=result.record_figures() | {"parameter_file_written": parameter_file is not None},
        passed=verdict.passed,
        tol_point_mm=verdict.tolerances.point_mm,
        tol_length_mm=verdict.tolerances.length_mm,
        session=session,
        **_provenance(
            profile, outputs, poses, parameter_file, journal_path, encoder_serials, recorded_utc
        ),
    )


def _provenance(
    profile: ArmProfile,
    outputs: Outputs,
    poses: PoseData,
    parameter_file: str | Path | None,
    journal_path: str | Path | None,
    encoder_serials: tuple[int | None, ...] | None,
    recorded_utc: str,
) -> dict[str, Any]:
    """What every record keeps of where a result came from: the arm, the software, the
    encoders, the operator, the journal, the files, the poses and when."""
    return {
        "arm": profile.name,
        "software_version": __version__,
        "encoder_serials": encoder_serials,
        "operator": outputs.operator,
        "journal_sha256": _sha256(journal_path),
        "files": {"parameter_file": _absolute(parameter_file), "journal": _absolute(journal_path)},
        "poses": poses,
        "recorded_utc": recorded_utc,
        "simulated": outputs.simulated,
    }


def finish(
    result: CalibrationResult,
    data: PoseData,
    profile: ArmProfile,
    checked: CheckedOutputs,
    *,
    lengths: tuple[LengthReference, ...] = (),
    journal_path: str | Path | None = None,
    encoder_serials: Sequence[int | None] | None = None,
    session: str | None = None,
    write_parameters: bool = True,
    job: JobContext | None = None,
) -> Finished:
    """Write the parameter file, compare with the arm's previous calibration, write the report
    and record the calibration; a ``result`` event says what was written and found, and the
    verdict (``result.verdict``).

    ``data`` is what was given to :func:`identify`; the report and the record keep the poses
    the fit used (``result.identification.screening``: outliers excluded, and named in the
    report). ``session`` says how the poses came (``new``, ``resumed``, ``reidentified``; None:
    a file). A passing result is written over the parameter file (the previous kept as
    ``.bak``). A failing one is too unless the file there passes (:func:`passing_file`) and
    not ``outputs.write_failed``: then it goes beside it (:func:`failed_beside`). With
    ``write_parameters`` False (the technician kept the file) no parameter file is written; the
    attempt is reported and recorded all the same, and the record says which
    (``figures.parameter_file_written``, ``files.parameter_file``).
    """
    outputs, verdict = checked.outputs, result.verdict
    emitter = (job or JobContext()).emitter
    used = data.subset(result.identification.screening.kept)  # the poses the fit kept
    out, kept = _destination(outputs, verdict.passed, write_parameters)
    serials = None if encoder_serials is None else tuple(encoder_serials)
    now = utc_now()
    record = record_from(
        result,
        used,
        profile,
        outputs,
        parameter_file=out,
        journal_path=journal_path,
        encoder_serials=serials,
        session=session,
        recorded_utc=now,
    )
    _check_places(outputs, "calibration")  # checked before the work: still so after it?
    parameter = None
    if out is not None:
        content = parameter_bytes(result.parameter_file(profile.name, lengths), out)
        parameter = (out, content)
        record = replace(record, parameter_file_sha256=hashlib.sha256(content).hexdigest())
    change = _change(record, profile, serials, outputs)
    doc = _calibration_doc(result, used, profile, record, change, lengths, outputs)
    written, record_id, backup = _commit(doc, record, outputs, parameter)
    headline = doc["header"]["verdict"]
    done = Finished(headline, out, written, record_id, change, backup, verdict=verdict, kept=kept)
    emitter.emit("result", **result.event_figures(), **done.to_dict())
    return done


def _destination(
    outputs: Outputs, passed: bool, write_parameters: bool
) -> tuple[Path | None, Path | None]:
    """Where the parameter file is written (None: nowhere), and the file kept as it was
    (None: none): the rule of :func:`finish`."""
    named = _named_file(outputs)
    if named is not None and not write_parameters:
        return None, named
    if named is not None and not (passed or outputs.write_failed):
        return (failed_beside(named), named) if passing_file(named, outputs) else (named, None)
    return named, None


def _change(
    record: Record,
    profile: ArmProfile,
    serials: tuple[int | None, ...] | None,
    outputs: Outputs,
) -> Comparison | None:
    """The calibration ``record`` against the arm's previous one (None: none recorded)."""
    previous = None
    if outputs.record:
        with Records(outputs.db, create=False) as records:  # made at the commit
            previous = records.previous_calibration(profile.name, serials)
    return compare(previous, record) if previous is not None else None


def _calibration_doc(
    result: CalibrationResult,
    used: PoseData,
    profile: ArmProfile,
    record: Record,
    change: Comparison | None,
    lengths: tuple[LengthReference, ...],
    outputs: Outputs,
) -> dict[str, Any]:
    """The calibration report's document: the identification on the poses it kept, the
    record's files and date, the change and the verdict, the length standards."""
    from armcal.report.content import calibration_report

    doc = calibration_report(
        result.identification,
        used,
        profile,
        _header(profile, record.encoder_serials, outputs, record.recorded_utc),
        files=record.files,
        change=None if change is None else change.to_dict(),
        judgement=result.verdict.line(),
    )
    doc["files"]["parameter_file_sha256"] = record.parameter_file_sha256
    certified = {ref.label(): ref.length_mm for ref in lengths}
    doc["length_standards"] = _length_standards(certified, outputs.references)
    return doc


def finish_verification(
    verification: Mapping[str, Any],
    parameters: np.ndarray,
    data: PoseData,
    profile: ArmProfile,
    checked: CheckedOutputs,
    *,
    journal_path: str | Path | None = None,
    encoder_serials: Sequence[int | None] | None = None,
    job: JobContext | None = None,
) -> Finished:
    """Report and record a verification of ``parameters`` on ``data``.

    ``verification`` is :meth:`armcal.calib.verification.Verification.to_dict` (``passed``, the
    tolerances, per-seat and per-bar figures), all of which the record keeps, with the
    calibration that wrote the verified parameter file (found by its hash).
    ``outputs.report_dir`` None puts the report next to the parameter file, linked as
    ``params.verify-report``.
    """
    from armcal.report.content import verification_report

    outputs = checked.outputs
    emitter = (job or JobContext()).emitter
    serials = None if encoder_serials is None else tuple(encoder_serials)
    now = utc_now()
    doc = verification_report(
        verification, parameters, data, profile, _header(profile, serials, outputs, now)
    )
    sha = _sha256(outputs.parameter_file)
    figures = _verification_figures(verification)
    verdict = doc["header"]["verdict"]
    record = _verification_record(
        figures, parameters, data, profile, outputs, verdict, sha, journal_path, serials, now
    )
    _check_places(outputs, "verification")  # checked before the work: still so after it?
    verified = _calibration_of(sha, outputs)
    if verified is not None:
        record = replace(record, verified_record=verified.id)
    doc["verification"]["calibration_record"] = record.verified_record
    doc["verification"]["parameter_file_sha256"] = sha
    certified = {b["placement"]: b["certified_mm"] for b in verification["lengths"]}
    doc["length_standards"] = _length_standards(certified, outputs.references)
    written, record_id, _ = _commit(doc, record, outputs)
    done = Finished(verdict, _named_file(outputs), written, record_id, kind="verification")
    emitter.emit("result", **_verification_event(figures, record), **done.to_dict())
    return done


def _verification_record(
    figures: dict[str, Any],
    parameters: np.ndarray,
    data: PoseData,
    profile: ArmProfile,
    outputs: Outputs,
    verdict: str,
    sha: str | None,
    journal_path: str | Path | None,
    serials: tuple[int | None, ...] | None,
    now: str,
) -> Record:
    """The record of a verification (``figures``: :func:`_verification_figures`) of
    ``parameters``, read from the parameter file of hash ``sha``, on ``data``."""
    return Record(
        kind="verification",
        parameters=np.asarray(parameters, dtype=float),
        std={},
        held=[],
        objective_mm=float(objective(parameters, data)[0]),
        data_sha256=data.digest(),
        verdict=verdict,
        figures=figures,
        parameter_file_sha256=sha,
        passed=bool(figures["passed"]),
        tol_point_mm=figures["tol_point_mm"],
        tol_length_mm=figures["tol_length_mm"],
        **_provenance(profile, outputs, data, outputs.parameter_file, journal_path, serials, now),
    )


def _verification_figures(verification: Mapping[str, Any]) -> dict[str, Any]:
    """What the record keeps of a verification: all of it, with its worst seat's deviation
    and its worst bar's error (None: none)."""
    return {
        **verification,
        "max_deviation_mm": max(
            (s["max_deviation_mm"] for s in verification["seats"]), default=None
        ),
        "max_length_error_mm": max(
            (abs(b["error_mm"]) for b in verification["lengths"]), default=None
        ),
    }


def _verification_event(figures: Mapping[str, Any], record: Record) -> dict[str, Any]:
    """The verification's own fields of its ``result`` event, in the event's order."""
    return {
        **{k: figures[k] for k in ("passed", "tol_point_mm", "tol_length_mm", "seats", "lengths")},
        "max_deviation_mm": figures["max_deviation_mm"],
        "max_length_error_mm": figures["max_length_error_mm"],
        "parameter_file_sha256": record.parameter_file_sha256,
        "verified_record": record.verified_record,
    }
