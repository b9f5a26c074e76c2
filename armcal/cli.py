"""The ``armcal`` command: one parser, subcommands contributed by small modules.

:data:`COMMANDS` names each subcommand, its module and its one-line help. Only the module of the
command being run is imported (``armcal --help`` imports none), so a quick command does not pay
for scipy and numba. Each module has ``register(parser)``, which adds the subcommand's options
and sets ``func`` to a callable taking the parsed namespace and the run's event stream
(:class:`armcal.commands.job_events.JobEvents`, which ``main`` ends with the exit status) and
returning an exit status, and, when the command writes files, ``files`` to a callable returning its
:class:`armcal.base.outputs.CommandFiles`: those are checked and locked
(:func:`armcal.base.outputs.claim`) before ``func`` starts. Exit statuses:
:mod:`armcal.base.exit_status`.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import itertools
import os
import sys
import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING, NoReturn

from armcal import __version__
from armcal.base import exit_status, streams, termination
from armcal.base.blas import limit_blas_threads
from armcal.base.errors import ArmcalError, NoAnswerError, SecondaryOutputError
from armcal.base.outputs import claim

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents

#: Subcommand: (its module, its one-line help).
COMMANDS = {
    "fk": ("armcal.commands.fk", "tip point of each pose (x_mm, y_mm, z_mm)"),
    "simulate-poses": (
        "armcal.commands.simulate_poses",
        "simulate a data set of seated poses and its truth",
    ),
    "solve": ("armcal.commands.solve", "identify the parameters from a pose file"),
    "encoders": ("armcal.commands.encoders", "show live joint angles and encoder status"),
    "simulate-encoders": (
        "armcal.commands.simulate_encoders",
        "simulate the arm's six encoders on a CAN bus or a Modbus pty",
    ),
    "acquire": (
        "armcal.commands.acquire",
        "capture still, distinct poses in each seat (journal + pose file)",
    ),
    "calibrate": (
        "armcal.commands.calibrate",
        "acquire poses, identify the parameters, write the parameter file",
    ),
    "tui": (
        "armcal.commands.tui",
        "the technician's screen: live encoders, capture, identification",
    ),
    "verify": (
        "armcal.commands.verify",
        "verify a parameter file at seats the fit did not use (pass/fail)",
    ),
    "export": ("armcal.commands.export", "write a journal's captured poses as a pose file (CSV)"),
    "reverify": (
        "armcal.commands.reverify",
        "ISO 10360-12 reverification: P_Size, P_Form, L_Dia, E_Uni against their MPEs",
    ),
    "history": (
        "armcal.commands.history",
        "list recorded calibrations; --compare A B: what changed between two",
    ),
}


class _Parser(argparse.ArgumentParser):
    """argparse, keeping an option error's message for the event stream's ``end``."""

    refused: str | None = None

    def error(self, message: str) -> NoReturn:
        _Parser.refused = f"{self.prog}: {message}"
        super().error(message)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser for ``argv``: every subcommand listed, the options of the one ``argv`` runs."""
    argv = sys.argv[1:] if argv is None else argv
    chosen = next((arg for arg in argv if not arg.startswith("-")), None)
    parser = _Parser(
        prog="armcal", description="Acquisition and calibration of 6-DOF measuring arms."
    )
    parser.add_argument("--version", action="version", version=f"armcal {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, summary) in COMMANDS.items():
        command = subparsers.add_parser(name, help=summary, description=summary)
        if name == chosen:
            importlib.import_module(module).register(command)
    return parser


def main(argv: list[str] | None = None) -> int:
    limit_blas_threads()
    the_program = argv is None  # not a call from Python (tests, scripts)
    if the_program:
        streams.guard_standard_streams()
    argv = sys.argv[1:] if argv is None else argv
    try:
        args = build_parser(argv).parse_args(argv)
    except SystemExit as refused:  # an option error: the events still end, with status 2
        if refused.code == exit_status.BAD_INPUT and _wants_json_events(argv):
            command = next((arg for arg in argv if not arg.startswith("-")), "armcal")
            refusal = _Parser.refused or "the options were refused"
            _job_events(command, json=True).end(exit_status.BAD_INPUT, refusal)
        raise
    events = _job_events(args.command, json=getattr(args, "events", None) == "json")
    status, error = _status(args, events)
    if the_program and threading.current_thread() is threading.main_thread():
        # the program's status is decided and every output written: a signal from now on (in
        # the interpreter's exit) must not turn it into 130 or 143
        termination.ignore_from_now()
    events.end(status, error)  # a job's event stream ends with its exit status
    try:
        sys.stdout.flush()  # a full stdout found here, not in the interpreter's exit
    except BrokenPipeError:
        _drop_stdout()
        return exit_status.STDOUT_CLOSED if status == exit_status.DONE else status
    return status


def _job_events(command: str, *, json: bool) -> JobEvents:
    """The run's event stream, which ``main`` ends (imported once the options are parsed:
    ``armcal --help`` loads no events)."""
    from armcal.commands.job_events import JobEvents

    return JobEvents(command, json=json)


def _working_folder() -> str | None:
    """The working folder; None when it was removed: a relative name cannot be resolved then
    (``os.getcwd()`` fails wherever a path is made absolute), and no file can be made in it."""
    try:
        return os.getcwd()
    except FileNotFoundError:
        return None


def _drop_stdout() -> None:
    """stdout's reader has gone (``| head -1``): what is left for it goes to /dev/null, so the
    interpreter's exit does not print a BrokenPipeError as it flushes."""
    streams.drop(sys.stdout)


def _wants_json_events(argv: Sequence[str]) -> bool:
    return "--events=json" in argv or any(
        a == "--events" and b == "json" for a, b in itertools.pairwise(argv)
    )


def _status(args: argparse.Namespace, events: JobEvents) -> tuple[int, str | None]:
    """Run the command: its exit status, and the error that ended it (None when it ran)."""
    files = getattr(args, "files", None)
    started_in = _working_folder()
    try:
        claimed = claim(files(args)) if files else contextlib.nullcontext()
        with termination.handling_termination(), claimed:
            status = int(args.func(args, events) or 0)
        if termination.received():  # a run that caught it and saved its journal
            raise termination.Terminated()
        return status, None
    except NoAnswerError as err:
        print(f"armcal {args.command}: the hardware never answered: {err}", file=sys.stderr)
        return exit_status.NO_HARDWARE, str(err)
    except SecondaryOutputError as err:
        print(f"armcal {args.command}: error: {err}", file=sys.stderr)
        return exit_status.SECONDARY_OUTPUT_FAILED, str(err)
    except ArmcalError as err:
        print(f"armcal {args.command}: error: {err}", file=sys.stderr)
        return exit_status.BAD_INPUT, str(err)
    except BrokenPipeError:  # stdout piped into head and the like, which has ended
        _drop_stdout()
        return exit_status.STDOUT_CLOSED, "stdout closed"
    except FileNotFoundError:
        if _working_folder() is not None:
            raise
        named = f" {started_in}" if started_in else ""
        error = (
            f"the working folder{named} no longer exists (removed before or during the run): "
            "nothing written in it"
        )
        print(f"armcal {args.command}: error: {error}", file=sys.stderr)
        return exit_status.BAD_INPUT, error
    except KeyboardInterrupt:
        signum = termination.received()
        if signum is not None:
            error = f"terminated ({termination.describe(signum)})"
            print(f"armcal {args.command}: {error}", file=sys.stderr)
            return termination.exit_status(signum), error
        print(f"armcal {args.command}: interrupted", file=sys.stderr)
        return exit_status.INTERRUPTED, "interrupted"
