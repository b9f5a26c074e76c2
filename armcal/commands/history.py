"""``armcal history``: the recorded calibrations and verifications, and what changed between two.

Lists the records database (``--db``: a file or ``postgresql://...``, else ``$ARMCAL_DB``, else
the user's data directory), oldest first, optionally of one arm. ``--compare A B`` shows every
parameter's change from record A to record B against its limit (3 combined standard
deviations), F of each record's parameters on its own and on the other's poses, and whether the
arm has changed; it compares two records of one kind and one arm only.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from armcal import api
from armcal.api.recorded import due_list
from armcal.base.escaping import terminal_text
from armcal.calib.parameters import NAMES, UNITS
from armcal.change import MOVE_SIGMAS
from armcal.commands.common import integer_in, print_json
from armcal.records import Record, locate

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    parser.add_argument("--arm", metavar="NAME", help="only this arm's records (profile name)")
    parser.add_argument(
        "--compare",
        nargs=2,
        type=integer_in(1, 2**63 - 1),  # a record id is an SQLite integer
        metavar=("A", "B"),
        help="compare records A and B",
    )
    parser.add_argument(
        "--db", metavar="PATH|URL", help="records database: a file, or postgresql://..."
    )
    parser.add_argument(
        "--due",
        action="store_true",
        help="each arm's last calibration and reverification and whether one is due",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace, events: JobEvents) -> int:
    if args.compare:
        first, second = args.compare
        compared = api.compare(first, second, db=args.db)
        if args.json:
            print_json(compared.to_dict())
        else:
            print_lines(comparison_lines(compared))
        return 0
    found = api.history(args.arm, args.db)
    if args.due:
        due = due_list(found)
        if args.json:
            print_json(due)
        else:
            print_lines(due_lines(due))
        return 0
    if args.json:
        print_json([listing_dict(r) for r in found])
    elif not found:
        where = locate(args.db)
        print_lines([f"no records{f' of arm {args.arm}' if args.arm else ''} in {where}"])
    else:
        print_lines(listing_lines(found))
    return 0


def print_lines(lines: list[str]) -> None:
    """Each line of a table on its own line: a name read from the database (another tool's
    rows, a hand edit) may hold a newline, shown escaped, as the streams show the rest."""
    print("\n".join(terminal_text(line, lines=False) for line in lines))


def due_lines(due: list[dict]) -> list[str]:
    lines = [
        f"{'arm':32}  {'last calibration':20}  {'last reverification':20}  {'due (UTC)':20}  status"
    ]
    for arm in due:
        name = (
            arm["arm"]
            if arm["encoder_serials"] is None
            else f"{arm['arm']} {arm['encoder_serials']}"
        )
        cal, rev = arm["last_calibration"], arm["last_reverification"]
        lines.append(
            f"{name:32}  {cal['recorded_utc'] if cal else '-':20}  "
            f"{rev['recorded_utc'] if rev else '-':20}  {arm['due_utc'] or '-':20}  {arm['status']}"
        )
    return lines


def listing_dict(record: Record) -> dict:
    """Everything the record holds (:meth:`armcal.records.Record.to_dict`)."""
    return record.to_dict()


def listing_lines(found: list[Record]) -> list[str]:
    lines = [f"{'id':>4}  {'recorded (UTC)':20}  {'kind':12}  {'arm':24}  {'F (mm)':>8}  verdict"]
    for r in found:
        lines.append(
            f"{r.id:>4}  {r.recorded_utc:20}  {r.kind:12}  {r.arm:24}  "
            f"{r.objective_mm:8.4f}  {_short(r.verdict)}"
        )
    return lines


def comparison_lines(compared: api.Compared) -> list[str]:
    comparison = compared.comparison
    a, b = comparison.old, comparison.new
    lines = [
        f"A: record {a.id}, {a.kind} of {a.identity()} on {a.recorded_utc}",
        f"B: record {b.id}, {b.kind} of {b.identity()} on {b.recorded_utc}",
        f"{'parameter':>10} {'A':>12} {'B':>12} {'B - A':>10} {'limit':>9}",
    ]
    moved = {m.name for m in comparison.moved}
    for i, name in enumerate(NAMES):
        limit = comparison.limits[name]
        unjudged = "held" if comparison.not_judged is None else "-"
        shown = unjudged if limit is None else f"{limit:9.4f}"
        flag = "  moved" if name in moved else ""
        lines.append(
            f"{name:>10} {a.parameters[i]:12.4f} {b.parameters[i]:12.4f} "
            f"{comparison.changes[name]:+10.4f} {shown:>9} {UNITS[i]}{flag}"
        )
    lines.append(f"limit: {MOVE_SIGMAS:g} sqrt(sd_A^2 + sd_B^2); held: not judged")
    for key, f in compared.f_mm.items():
        if f is not None:
            lines.append(f"F {key.removesuffix('_mm').replace('_', ' ')}: {f:.4f} mm")
    lines.append(comparison.message())
    if comparison.predicted_differently is not None:
        lines.append(comparison.predicted_differently)
    return lines


def _short(text: str, width: int = 70) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."
