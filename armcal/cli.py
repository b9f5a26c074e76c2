"""The ``armcal`` command: one parser, subcommands contributed by small modules.

Each module in ``COMMAND_MODULES`` has ``register(subparsers)`` which adds its subcommand and
sets ``func`` to a callable taking the parsed namespace and returning an exit status.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from armcal.errors import ArmcalError

COMMAND_MODULES = (
    "armcal.commands.fk",
    "armcal.commands.simulate_poses",
    "armcal.commands.solve",
    "armcal.commands.encoders",
    "armcal.commands.simulate_encoders",
    "armcal.commands.acquire",
    "armcal.commands.calibrate",
    "armcal.commands.tui",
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
    try:
        return int(args.func(args) or 0)
    except ArmcalError as err:
        args.error = str(err)
        print(f"armcal {args.command}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head and the like: not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        args.error = "interrupted"
        print(f"armcal {args.command}: interrupted", file=sys.stderr)
        return 130
