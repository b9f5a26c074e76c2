"""Writing a job's results: the parameter file, the report, the record, and the ``result`` event.

:func:`finish` writes and records a calibration, :func:`finish_verification` a verification;
:class:`Outputs` says where, :class:`Finished` what was written.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from armcal import __version__
from armcal.base import termination
from armcal.base.errors import ArmcalError, OutputError, SecondaryOutputError
from armcal.calib.identify import Identification
from armcal.calib.objective import objective
from armcal.calib.paramfile import ParameterFile, write_parameter_file
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference
from armcal.change import Comparison, compare
from armcal.events import Emitter
from armcal.records import Record, Records, default_path


def parameter_file(
    result: Identification, arm_name: str, lengths: tuple[LengthReference, ...]
) -> ParameterFile:
    """The controller's parameter file of an identification (``docs/formats.md``)."""
    evaluation = result.after.get("holdout", result.after["train"])
    identification = {
        "algorithm": result.algorithm,
        "objective_before_mm": result.written["before"].objective_mm,
        "objective_after_mm": result.written["after"].objective_mm,
        "pose_count": result.train_poses + result.holdout_poses,
        "data_sha256": result.data_sha256,
        "held_fixed": result.held,
        "length_references_mm": {ref.label(): ref.length_mm for ref in lengths},
        "validation_objective_mm": evaluation.objective_mm,  # the training fit, held-out poses
        "excluded_poses": [p.row for p in result.screening.excluded],  # 1-based pose numbers
        "predicted_accuracy": result.accuracy.file_table(),
    }
    return ParameterFile(result.parameters, arm_name, identification)


@dataclass(frozen=True)
class Outputs:
    """Where a job's results go. ``report_dir`` None: next to the parameter file
    (``params.report/``); ``db`` None: :func:`armcal.records.default_path`."""

    parameter_file: str | Path | None
    report_dir: str | Path | None = None
    db: str | Path | None = None
    record: bool = True
    operator: str | None = None

    def report_folder(self) -> Path | None:
        if self.report_dir is not None:
            return Path(self.report_dir)
        if self.parameter_file is None:
            return None
        return Path(self.parameter_file).with_suffix(".report")


@dataclass
class Finished:
    """What :func:`finish` wrote and found."""

    verdict: str
    parameter_file: Path | None
    report_files: list[Path] = field(default_factory=list)
    record_id: int | None = None
    #: Against the arm's previous calibration (None: none recorded).
    change: Comparison | None = None
    #: The previous parameter file, kept as ``<name>.bak`` (None: there was none).
    parameter_backup: Path | None = None
    kind: str = "calibration"

    def to_dict(self) -> dict[str, Any]:
        return {
            "verdict": self.verdict,
            "parameter_file": None if self.parameter_file is None else str(self.parameter_file),
            "report": [str(p) for p in self.report_files],
            "record": self.record_id,
            "change": None if self.change is None else self.change.to_dict(),
        }


def _figures(result: Identification) -> dict[str, Any]:
    """What the record keeps of an identification's figures: F before and after on each set
    of poses, the condition number, and the predicted accuracy's headline figures."""
    figures = {
        **result.to_dict()["objective_mm"],
        "condition_number": result.precision.condition_number,
    }
    accuracy = result.accuracy.to_dict()
    headline = ("worst_point_um", "median_point_um", "worst_length_um", "median_length_um")
    return figures | {key: accuracy[key] for key in headline}


def _sha256(path: str | Path | None) -> str | None:
    if path is None or not Path(path).exists():
        return None
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _header(profile: ArmProfile, serials: Sequence[int | None] | None, operator: str | None):
    from armcal.report.content import Header

    return Header(
        profile.name,
        profile.source,
        None if serials is None else tuple(serials),
        operator,
    )


def _check_report_folder(outputs: Outputs) -> None:
    """A report folder that cannot be made, or that is the parameter file, holds it or the
    records database, stops the job before any file is written."""
    from armcal.report.writer import check_folder

    db = (outputs.db or default_path()) if outputs.record else None
    paper = outputs.parameter_file
    if db is not None and paper is not None and os.path.realpath(paper) == os.path.realpath(db):
        raise OutputError(
            f"{paper} is both the parameter file and the records database (--db): give them "
            "different names"
        )
    folder = outputs.report_folder()
    if folder is None:
        return
    check_folder(folder)
    where = Path(os.path.realpath(folder))
    others = {"the parameter file": outputs.parameter_file, "the records database": db}
    for what, path in others.items():
        if path is None:
            continue
        other = Path(os.path.realpath(path))
        if other == where or where in other.parents or other in where.parents:
            raise OutputError(
                f"report folder {folder}: it would hold or replace {what} {path}; "
                "give --report another folder"
            )


def _write_and_record(
    doc: dict[str, Any],
    record: Record,
    outputs: Outputs,
    records: Records | None,
    primary: Callable[[], Path | None] | None = None,
) -> tuple[list[Path], int | None, Path | None]:
    """Render the report in memory, then commit: ``primary()`` (the parameter file), the
    report's files, the record, with Ctrl-C and SIGTERM held back meanwhile. A failure before
    the commit leaves every old file; one after the primary output is a
    :class:`SecondaryOutputError` (exit 4) saying what was and was not written."""
    from armcal.report.writer import render_report, write_files  # matplotlib: only if needed

    folder = outputs.report_folder()
    files = render_report(doc) if folder is not None else []
    written: list[Path] = []
    record_id = None
    with termination.signals_held():
        backup = primary() if primary is not None else None
        try:
            if folder is not None:
                written = write_files(folder, files)
            if records is not None:
                paths = {**record.files, "report": None if folder is None else str(folder)}
                verdict = doc["header"]["verdict"]
                record_id = records.add(replace(record, files=paths, verdict=verdict))
        except (ArmcalError, OSError) as err:
            if primary is None or outputs.parameter_file is None:
                raise
            kept = f" (the previous one is {backup})" if backup is not None else ""
            raise SecondaryOutputError(
                f"{outputs.parameter_file} is written{kept}, but not everything else: {err}"
            ) from err
    return written, record_id, backup


def finish(
    result: Identification,
    data: PoseData,
    profile: ArmProfile,
    outputs: Outputs,
    *,
    lengths: tuple[LengthReference, ...] = (),
    journal_path: str | Path | None = None,
    encoder_serials: Sequence[int | None] | None = None,
    emitter: Emitter | None = None,
) -> Finished:
    """Write the parameter file, compare with the arm's previous calibration, write the report
    and record the calibration; a ``result`` event says what was written and found.

    ``data`` is what was given to :func:`identify`; the report and the record keep the poses
    the fit used (``result.screening``: outliers excluded, and named in the report).
    """
    from armcal.report.content import calibration_report, calibration_verdict

    emitter = emitter or Emitter(None, "finish")
    used = data.subset(result.screening.kept)  # the poses the fit kept (outliers excluded)
    out = None if outputs.parameter_file is None else Path(outputs.parameter_file)
    serials = None if encoder_serials is None else tuple(encoder_serials)
    record = Record(
        kind="calibration",
        arm=profile.name,
        parameters=result.parameters,
        std=dict(result.precision.std),
        held=list(result.held),
        objective_mm=result.written["after"].objective_mm,
        data_sha256=result.data_sha256,
        verdict=calibration_verdict(result),
        software_version=__version__,
        encoder_serials=serials,
        operator=outputs.operator,
        journal_sha256=_sha256(journal_path),
        figures=_figures(result),
        files={
            "parameter_file": None if out is None else str(out),
            "journal": None if journal_path is None else str(journal_path),
        },
        poses=used,
    )
    with contextlib.ExitStack() as stack:
        # the records open first: a database that cannot be opened stops before any file
        _check_report_folder(outputs)  # before the records open: they create the database
        records = stack.enter_context(Records(outputs.db)) if outputs.record else None
        content = parameter_file(result, profile.name, lengths)
        previous = records.previous_calibration(profile.name, serials) if records else None
        change = compare(previous, record) if previous is not None else None
        doc = calibration_report(
            result,
            used,
            profile,
            _header(profile, serials, outputs.operator),
            files=record.files,
            change=None if change is None else change.to_dict(),
        )
        written, record_id, backup = _write_and_record(
            doc,
            record,
            outputs,
            records,
            None if out is None else lambda: write_parameter_file(out, content),
        )
    done = Finished(doc["header"]["verdict"], out, written, record_id, change, backup)
    emitter.emit(
        "result",
        objective_before_mm=result.written["before"].objective_mm,
        objective_after_mm=result.written["after"].objective_mm,
        parameters=[float(v) for v in result.parameters],
        held=list(result.held),
        **done.to_dict(),
    )
    return done


def finish_verification(
    verification: Mapping[str, Any],
    parameters: np.ndarray,
    data: PoseData,
    profile: ArmProfile,
    outputs: Outputs,
    *,
    journal_path: str | Path | None = None,
    encoder_serials: Sequence[int | None] | None = None,
    emitter: Emitter | None = None,
) -> Finished:
    """Report and record a verification of ``parameters`` on ``data``.

    ``verification`` is :meth:`armcal.calib.verification.Verification.to_dict` (``passed``, the
    tolerances, per-seat and per-bar figures); ``outputs.report_dir`` None puts the report
    next to the parameter file as ``params.verify-report/``.
    """
    from armcal.report.content import verification_report

    emitter = emitter or Emitter(None, "verify")
    serials = None if encoder_serials is None else tuple(encoder_serials)
    if outputs.report_dir is None and outputs.parameter_file is not None:
        folder = Path(outputs.parameter_file).with_suffix(".verify-report")
        outputs = replace(outputs, report_dir=folder)
    doc = verification_report(
        verification, parameters, data, profile, _header(profile, serials, outputs.operator)
    )
    files = {
        "parameter_file": None if outputs.parameter_file is None else str(outputs.parameter_file),
        "journal": None if journal_path is None else str(journal_path),
    }
    doc["files"] = files
    record = Record(
        kind="verification",
        arm=profile.name,
        parameters=np.asarray(parameters, dtype=float),
        std={},
        held=[],
        objective_mm=float(objective(parameters, data)[0]),
        data_sha256=data.digest(),
        verdict=doc["header"]["verdict"],
        software_version=__version__,
        encoder_serials=serials,
        operator=outputs.operator,
        journal_sha256=_sha256(journal_path),
        figures={"passed": bool(verification["passed"])},
        files=files,
        poses=data,
    )
    with contextlib.ExitStack() as stack:
        _check_report_folder(outputs)  # before the records open: they create the database
        records = stack.enter_context(Records(outputs.db)) if outputs.record else None
        written, record_id, _ = _write_and_record(doc, record, outputs, records)
    done = Finished(doc["header"]["verdict"], None, written, record_id, kind="verification")
    emitter.emit("result", passed=bool(verification["passed"]), **done.to_dict())
    return done
