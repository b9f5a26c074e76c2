"""The captured journal as the calibrate screen reads it (no Textual): its poses counted per
seat, and which seats lack their least before it can be identified (as ``armcal calibrate``
requires)."""

from __future__ import annotations

from armcal.acquisition.capture import CaptureMachine
from armcal.acquisition.journal import Journal, read_journal
from armcal.base.errors import ArmcalError
from armcal.tui.session import Session


def captured(session: Session) -> tuple[Journal, CaptureMachine]:
    """The journal and a state machine holding its poses (to count and judge them).

    :raises ArmcalError: no journal, a bad one, or one naming other seats.
    """
    journal = read_journal(session.journal_path)
    machine = CaptureMachine(session.capture, session.profile.nominal, poses=journal.poses)
    return journal, machine


def journal_text(session: Session) -> str:
    """The screen's journal line: its poses per seat, or why there are none."""
    try:
        journal, machine = captured(session)
    except ArmcalError as err:
        return f"{err}: capture the poses first (c)"
    counts = ", ".join(f"{s} {n}" for s, n in machine.counts().items())
    return f"journal {journal.path}: {len(journal.poses)} poses ({counts})"


def shortfall(session: Session, machine: CaptureMachine) -> str:
    """Each seat's poses against the least it needs ("A 3/20, B 20/20") when one lacks them;
    "" when every seat has its least (a guided capture goes beyond)."""
    need = session.capture.poses_per_seat
    counts = machine.counts()
    if all(n >= need for n in counts.values()):
        return ""
    return ", ".join(f"{s} {n}/{need}" for s, n in counts.items())
