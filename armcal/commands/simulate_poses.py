"""``armcal simulate-poses``: poses of a simulated arm, with known truth, seated in cones."""

from __future__ import annotations

import argparse
import sys
import time
from typing import TYPE_CHECKING

from armcal.base.atomicfile import atomic_write_all
from armcal.base.errors import ConfigError
from armcal.base.outputs import CommandFiles
from armcal.calib.paramfile import ParameterFile, parameter_bytes
from armcal.calib.posefile import format_poses
from armcal.commands.common import (
    Renamed,
    add_length_option,
    add_profile_option,
    file_path,
    integer_in,
    lengths_dict,
    number_in,
    profile_from,
    seat_names,
    seed_type,
)
from armcal.drivers.config import MAX_COUNTS_PER_REV
from armcal.sim_fixtures.arm import Noise, simulate_capture

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents

#: A simulation of this many poses or more says its progress on stderr.
PROGRESS_POSES = 2_000


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    add_profile_option(parser)
    parser.add_argument(
        "--seats",
        "--cones",
        action=Renamed,
        default="A",
        help="seat labels, comma separated (A,B,C,D)",
    )
    parser.add_argument(
        "--poses-per-seat",
        "--n",
        action=Renamed,
        type=integer_in(1, 100_000),
        default=100,
        help="poses per seat (default 100)",
    )
    parser.add_argument(
        "--seed", type=seed_type, default=0, help="seed of the true arm and the poses"
    )
    parser.add_argument(
        "--out", required=True, type=file_path, metavar="CSV", help="pose file to write"
    )
    parser.add_argument(
        "--truth", type=file_path, metavar="TOML", help="truth to write (parameter-file format)"
    )
    add_length_option(
        parser,
        "a bar: seat B placed exactly MM from seat A; repeatable (with C-B=MM too, B is placed"
        " at both lengths: the bar moved to a second placement)",
    )
    noise = number_in(0.0, 10.0, zero=True)
    parser.add_argument("--encoder-noise-deg", type=noise, default=Noise.encoder_deg)
    parser.add_argument("--seating-noise-mm", type=noise, default=Noise.seating_mm)
    parser.add_argument(
        "--counts-per-rev", type=integer_in(2, MAX_COUNTS_PER_REV), default=Noise.counts_per_rev
    )
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    return CommandFiles({"--out": args.out, "--truth": args.truth}, {"--profile": args.profile})


def run(args: argparse.Namespace, events: JobEvents) -> int:
    profile = profile_from(args)
    seats = list(seat_names(args.seats))
    if not seats or len(set(seats)) != len(seats):  # "" ended in a traceback, A,A doubled seat A
        raise ConfigError(f"--seats: distinct seat names, comma separated, got {args.seats!r}")
    noise = Noise(args.encoder_noise_deg, args.counts_per_rev, args.seating_noise_mm)
    start_s = time.monotonic()

    def progress(seat: str) -> None:  # 4 x 100000 poses take minutes: say it goes on
        done = seats.index(seat) + 1
        print(
            f"seat {seat}: {args.poses_per_seat} poses ({done} of {len(seats)} seats, "
            f"{time.monotonic() - start_s:.0f} s)",
            file=sys.stderr,
        )

    lengths = lengths_dict(args.length)
    try:
        sim = simulate_capture(
            profile,
            seats=seats,
            n_per_seat=args.poses_per_seat,
            seed=args.seed,
            lengths_mm=lengths,
            noise=noise,
            progress=progress if args.poses_per_seat * len(seats) >= PROGRESS_POSES else None,
        )
    except ConfigError as err:  # a seat moved out of reach by a bar: say which bar did it
        bars = [f"{a}-{b}={mm:g}" for (a, b), mm in lengths.items()]
        if not bars or "could not place" not in str(err):
            raise
        raise ConfigError(
            f"{err}: --length {' '.join(bars)} puts a seat where the arm cannot reach it; "
            "give a length the arm can span"
        ) from None
    writes = [(args.out, format_poses(sim.data).encode(), False)]
    if args.truth:
        simulation = {
            "seed": args.seed,
            "profile": profile.source,
            "encoder_noise_deg": noise.encoder_deg,
            "counts_per_rev": noise.counts_per_rev,
            "seating_noise_mm": noise.seating_mm,
            "cones_mm": {k: [float(v) for v in p] for k, p in sim.seat_points_mm.items()},
            "lengths_mm": {f"{a}-{b}": v for (a, b), v in sim.lengths_mm.items()},
        }
        truth = ParameterFile(
            sim.truth, profile.name, {"algorithm": "truth (simulated)"}, {"simulation": simulation}
        )
        writes.append((args.truth, parameter_bytes(truth, args.truth), True))
    atomic_write_all(writes)  # both or neither: a full disk at the truth leaves no pose file
    print(f"wrote {len(sim.data)} poses in seat(s) {', '.join(seats)} to {args.out}")
    for (a, b), length in sim.lengths_mm.items():
        print(f"bar {a}-{b}: {length:.6f} mm")
    return 0
