"""The options of the commands that write results: report folder, operator, records database,
and ``--events json``; and the job's event stream they choose."""

from __future__ import annotations

import argparse
import sys

from armcal.api import Outputs, check_outputs
from armcal.commands.common import file_path
from armcal.events import Emitter, Event, EventCallback, human_text, json_lines


def add_output_options(parser: argparse.ArgumentParser) -> None:
    """``--report DIR``, ``--operator NAME``, ``--db PATH``."""
    parser.add_argument(
        "--report",
        type=file_path,
        metavar="DIR",
        help="report folder, new or empty (default: a folder of its own in params.reports/ "
        "next to --out, params.report linking to the latest)",
    )
    parser.add_argument("--operator", metavar="NAME", help="who ran it, for the report header")
    parser.add_argument(
        "--db",
        type=file_path,
        metavar="PATH|URL",
        help="records database: a file, or postgresql://user@host:port/db (default $ARMCAL_DB, "
        "else $XDG_DATA_HOME/armcal/records.sqlite)",
    )


def add_events_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--events",
        choices=("text", "json"),
        default="text",
        help="json: one JSON object per line on stdout for every event (docs/events.md); "
        "the human text goes to stderr",
    )


def outputs_from(args: argparse.Namespace, parameter_file: str | None) -> Outputs:
    """The job's outputs, checked before the work (:func:`armcal.api.check_outputs`); a
    default records database that cannot be written is a warning on stderr."""
    outputs, warning = check_outputs(
        Outputs(
            parameter_file,
            args.report,
            args.db,
            operator=args.operator,
            simulated=bool(getattr(args, "simulate", False)),
        )
    )
    if warning:
        print(f"armcal: {warning}", file=sys.stderr)
    return outputs


def job_emitter(args: argparse.Namespace, command: str) -> Emitter:
    """The job's events: human text on stderr, and JSON lines on stdout with ``--events json``.

    The emitter is kept on ``args`` so that :func:`armcal.cli.main` can end the stream with an
    ``error`` event when the job fails.
    """
    text = human_text(sys.stderr)
    callback: EventCallback = text
    if getattr(args, "events", "text") == "json":
        lines = json_lines(sys.stdout)

        def both(event: Event) -> None:
            lines(event)
            text(event)

        callback = both
    args.emitter = Emitter(callback, command)
    return args.emitter


def report_stream(args: argparse.Namespace):
    """Where the human summary goes: stdout, or stderr when stdout carries JSON events."""
    return sys.stderr if getattr(args, "events", "text") == "json" else sys.stdout
