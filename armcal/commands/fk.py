"""``armcal fk``: the tip point of each pose, as the arm's controller computes it."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from armcal.base.atomicfile import atomic_write_bytes
from armcal.base.outputs import CommandFiles
from armcal.calib.kinematics import tip_points
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.posefile import read_poses
from armcal.commands.common import add_profile_option, file_path, profile_from

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    parser.add_argument("--poses", required=True, type=file_path, metavar="CSV", help="pose file")
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--params", type=file_path, metavar="FILE", help="parameter file to compute with"
    )
    add_profile_option(group)
    parser.add_argument(
        "--out", type=file_path, metavar="CSV", help="write here instead of standard output"
    )
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    return CommandFiles(
        {"--out": args.out},
        {"--poses": args.poses, "--params": args.params, "--profile": args.profile},
    )


def run(args: argparse.Namespace, events: JobEvents) -> int:
    params = (
        read_parameter_file(args.params).parameters if args.params else profile_from(args).nominal
    )
    data = read_poses(args.poses)
    tips = tip_points(params, data.pose_set)[0]
    text = "x_mm,y_mm,z_mm\n" + "".join(f"{x:.6f},{y:.6f},{z:.6f}\n" for x, y, z in tips)
    if args.out:
        atomic_write_bytes(args.out, text.encode(), backup=False)
    else:
        sys.stdout.write(text)
    return 0
