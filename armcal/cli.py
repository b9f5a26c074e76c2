"""The ``armcal`` command: one parser, subcommands contributed by small modules.

Each module in ``COMMAND_MODULES`` has ``register(subparsers)`` which adds its subcommand and
sets ``func`` to a callable taking the parsed namespace and returning an exit status, and, when
the command writes files, ``files`` to a callable returning its
:class:`armcal.outputs.CommandFiles`: those are checked and locked
(:func:`armcal.outputs.claim`) before ``func`` starts. Exit statuses: :mod:`armcal.exit_status`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from contextlib import nullcontext

from armcal import exit_status, termination
from armcal.errors import ArmcalError
from armcal.outputs import claim

COMMAND_MODULES = (
    "armcal.commands.fk",
    "armcal.commands.simulate_poses",
    "armcal.commands.solve",
    "armcal.commands.encoders",
    "armcal.commands.simulate_encoders",
    "armcal.commands.acquire",
    "armcal.commands.calibrate",
    "armcal.commands.tui",
    "armcal.commands.verify",
    "armcal.commands.history",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="armcal", description="Acquisition and calibration of 6-DOF measuring arms."
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    status = _status(args)
    emitter = getattr(args, "emitter", None)  # a job's event stream ends with its exit status
    if emitter is not None:
        emitter.emit("end", status=status, error=getattr(args, "error", None))
    return status


def _status(args: argparse.Namespace) -> int:
    files = getattr(args, "files", None)
    try:
        with termination.handling_sigterm(), claim(files(args)) if files else nullcontext():
            status = int(args.func(args) or 0)
        if termination.received():  # a run that caught it and saved its journal
            raise termination.Terminated()
        return status
    except ArmcalError as err:
        args.error = str(err)
        print(f"armcal {args.command}: error: {err}", file=sys.stderr)
        return exit_status.BAD_INPUT
    except BrokenPipeError:  # output piped into head and the like: not an error of ours
        sys.stderr.close()
        return exit_status.DONE
    except KeyboardInterrupt:
        if termination.received():
            args.error = "terminated (SIGTERM)"
            print(f"armcal {args.command}: terminated (SIGTERM)", file=sys.stderr)
            return exit_status.TERMINATED
        args.error = "interrupted"
        print(f"armcal {args.command}: interrupted", file=sys.stderr)
        return exit_status.INTERRUPTED
