"""Writing a judged result as ``armcal calibrate`` does (no Textual): the parameter file unless
kept, the report and the record, or why not and the exit status. The calibrate screen runs it
in its report worker (the report takes seconds)."""

from __future__ import annotations

from dataclasses import dataclass

from armcal import api
from armcal.acquisition.journal import read_journal
from armcal.base import exit_status
from armcal.base.errors import ArmcalError, SecondaryOutputError
from armcal.calib.posedata import PoseData
from armcal.tui.session import Session


@dataclass(frozen=True)
class WriteOutcome:
    """What was written, or (``finished`` None) why not and the exit status."""

    finished: api.Finished | None
    error: str = ""
    status: int = 0


def write_result(
    session: Session,
    result: api.CalibrationResult,
    data: PoseData,
    *,
    write_parameters: bool,
    reidentified: bool,
) -> WriteOutcome:
    """The parameter file (unless kept), the report and the record, as calibrate's.

    :raises ArmcalError: the journal cannot be read (the worker fails, as on any worker error).
    """
    journal = read_journal(session.journal_path)
    try:
        outputs = api.check_outputs(  # the technician was asked: a failing result may be
            api.Outputs(  # written
                session.out_path,
                db=session.db,
                record=session.record,
                simulated=session.source.truth is not None,
                write_failed=True,
            )
        )
        finished = api.finish(
            result,
            data,
            session.profile,
            outputs,
            lengths=session.lengths,
            journal_path=session.journal_path,
            encoder_serials=journal.encoder_serials(),
            session=api.session_of(journal, reidentified=reidentified),
            write_parameters=write_parameters,
        )
    except SecondaryOutputError as err:
        return WriteOutcome(None, str(err), exit_status.SECONDARY_OUTPUT_FAILED)
    except ArmcalError as err:
        return WriteOutcome(None, str(err), exit_status.BAD_INPUT)
    return WriteOutcome(finished)
