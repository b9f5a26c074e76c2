"""The options of the commands that write results: report folder, operator, records database,
and ``--events json`` (the stream it chooses: :mod:`armcal.commands.job_events`)."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from armcal import api
from armcal.base.clock import MAX_INTERVAL_DAYS
from armcal.base.errors import ConfigError
from armcal.base.inputfiles import printable_name, read_toml
from armcal.commands.common import file_path, integer_in, number_in
from armcal.records import locate

if TYPE_CHECKING:
    from armcal.api import CheckedOutputs


def add_output_options(parser: argparse.ArgumentParser) -> None:
    """``--report DIR``, ``--operator NAME``, ``--db PATH``, ``--interval-days N``."""
    parser.add_argument(
        "--report",
        type=file_path,
        metavar="DIR",
        help="report folder, new or empty (default: a folder of its own in params.reports/ "
        "next to --out, params.report linking to the latest)",
    )
    parser.add_argument(
        "--operator", type=operator_name, metavar="NAME", help="who ran it, for the report header"
    )
    parser.add_argument(
        "--temperature",
        type=number_in(-40.0, 60.0),
        metavar="C",
        help="the temperature at the arm during the job (deg C), for the certificate",
    )
    parser.add_argument(
        "--db",
        type=file_path,
        metavar="PATH|URL",
        help="records database: a file, or postgresql://user@host:port/db (default $ARMCAL_DB, "
        "else $XDG_DATA_HOME/armcal/records.sqlite)",
    )
    parser.add_argument(
        "--interval-days",
        type=integer_in(1, MAX_INTERVAL_DAYS),
        metavar="N",
        help="the next reverification is due N days on: recorded (armcal history --due)",
    )


def operator_name(text: str) -> str:
    """``--operator``: a name for the report's header and the history table, printable."""
    if not printable_name(text):
        raise argparse.ArgumentTypeError(
            f"{text[:60]!r}: a name, not empty, without control characters (a newline, a tab)"
        )
    return text


def add_write_failed_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--write-failed",
        action="store_true",
        help="a result that fails its tolerances replaces a passing parameter file (default: "
        "it is written beside it, as params.failed.toml, and the passing one is kept)",
    )


def add_events_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--events",
        choices=("text", "json"),
        default="text",
        help="json: one JSON object per line on stdout for every event (docs/events.md); "
        "the human text goes to stderr",
    )


def records_file(args: argparse.Namespace) -> dict[str, str | None]:
    """The records database as a file the command keeps (:class:`CommandFiles`), checked
    against its outputs before the work: ``calibrate --journal n.sqlite --db n.sqlite``
    captured everything first."""
    location = locate(args.db)
    return {"--db": None if location.path is None else str(location.path)}


def outputs_from(args: argparse.Namespace, parameter_file: str | None) -> CheckedOutputs:
    """The job's outputs, checked before the work (:func:`armcal.api.check_outputs`); a
    default records database that cannot be written is a warning on stderr. (``armcal tui``
    has ``--db`` of these options only.)"""
    checked = api.check_outputs(
        api.Outputs(
            parameter_file,
            getattr(args, "report", None),
            args.db,
            operator=getattr(args, "operator", None),
            temperature_c=getattr(args, "temperature", None),
            references=references_from(getattr(args, "config", None)),
            simulated=bool(getattr(args, "simulate", False)),
            interval_days=getattr(args, "interval_days", None),
            write_failed=bool(getattr(args, "write_failed", False)),
        )
    )
    if checked.warning:
        print(f"armcal: {checked.warning}", file=sys.stderr)
    return checked


#: What a ``[references."A-B"]`` table of the configuration may say of a length standard.
_REFERENCE_KEYS = {"identity": str, "certificate": str, "uncertainty_um": float}


def references_from(config: str | None) -> dict[str, dict[str, Any]]:
    """The ``[references]`` table of the ``--config`` file: per bar (``"A-B"``) the length
    standard's ``identity``, ``certificate`` and ``uncertainty_um`` (expanded, k = 2).

    :raises ConfigError: an unknown key or a value of the wrong kind, naming it.
    """
    if config is None:
        return {}
    table = read_toml(config).get("references", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{config}: [references] must be a table of bars")
    found: dict[str, dict[str, Any]] = {}
    for bar, entry in table.items():
        where = f"{config}: [references.{bar}]"
        if not isinstance(entry, dict):
            raise ConfigError(f"{where} must be a table")
        unknown = sorted(set(entry) - set(_REFERENCE_KEYS))
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}")
        u = entry.get("uncertainty_um")
        if u is not None and (isinstance(u, bool) or not isinstance(u, int | float) or not u > 0):
            raise ConfigError(f"{where}: uncertainty_um must be a number above 0, got {u!r}")
        for key in ("identity", "certificate"):
            if key in entry and not isinstance(entry[key], str):
                raise ConfigError(f"{where}: {key} must be text, got {entry[key]!r}")
        found[bar.replace(" ", "")] = dict(entry)
    return found


def report_stream(args: argparse.Namespace):
    """Where the human summary goes: stdout, or stderr when stdout carries JSON events."""
    return sys.stderr if getattr(args, "events", "text") == "json" else sys.stdout
