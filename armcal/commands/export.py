"""``armcal export``: a journal's captured poses as a pose file (CSV), for ``armcal solve``.

The pose file holds the readings and seat labels the journal keeps, so ``armcal solve`` on it
reports the same ``data_sha256`` as the calibration's record (a hash of those readings and
labels, not of a file) and, with the same options, identifies the same parameters.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from armcal.acquisition.journal import read_journal
from armcal.base.outputs import CommandFiles
from armcal.commands.common import file_path

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    parser.add_argument("journal", type=file_path, metavar="JOURNAL", help="capture journal")
    parser.add_argument(
        "--out", required=True, type=file_path, metavar="poses.csv", help="pose file to write"
    )
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    return CommandFiles({"--out": args.out}, {"JOURNAL": args.journal})


def run(args: argparse.Namespace, events: JobEvents) -> int:
    journal = read_journal(args.journal)
    journal.export_poses(args.out)
    data = journal.pose_data()
    print(f"wrote {len(data)} poses to {args.out} (data_sha256 {data.digest()})")
    return 0
