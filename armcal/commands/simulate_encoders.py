"""``armcal simulate-encoders``: six simulated encoders driven by an operator moving the arm.

The same program ``--simulate`` starts as a child process (:mod:`armcal.sim_fixtures.device`);
started by hand it prints the ``armcal encoders ...`` line that reads it.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import TYPE_CHECKING

from armcal.acquisition.capture import MAX_POSES_PER_SEAT
from armcal.commands.acquire import simulator_settings
from armcal.commands.common import (
    add_length_option,
    add_profile_option,
    file_path,
    integer_in,
    number_in,
    seat_names,
    seed_type,
)
from armcal.drivers.config import MAX_COUNTS_PER_REV
from armcal.sim_fixtures.device import SimulatorSettings

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents

#: The defaults, the simulator's own.
DEFAULT = SimulatorSettings()


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Six CiA 406 CAN nodes or a Modbus RTU line on a pty, running until stopped (Ctrl-C). "
        "The angles are those of a probe held in a seat while an operator moves the arm from "
        "seat to seat. Prints the armcal encoders command that reads them."
    )
    _add_device_options(parser)
    _add_operator_options(parser)
    parser.add_argument(
        "--duration-s",
        type=number_in(0.0, 1e7),
        help="stop after this many seconds (default: until Ctrl-C)",
    )
    add_profile_option(parser)
    add_length_option(parser, "place seat B MM from seat A (a bar); repeatable")
    parser.set_defaults(func=run)


def _add_device_options(parser: argparse.ArgumentParser) -> None:
    """The encoders' side: the transport, where the nodes sit, their resolution and speed."""
    parser.add_argument("--transport", choices=("can", "serial"), required=True)
    parser.add_argument(
        "--interface",
        help="python-can interface the nodes sit on (CAN); default socketcan on vcan0 where it "
        "exists, else armcal_sim (a bus between processes on this host)",
    )
    parser.add_argument(
        "--channel", help="python-can channel (CAN); armcal_sim: the socket path (default: new)"
    )
    parser.add_argument(
        "--counts-per-rev",
        type=integer_in(2, MAX_COUNTS_PER_REV),
        default=DEFAULT.counts_per_rev,
        help=f"resolution of every encoder (default {DEFAULT.counts_per_rev})",
    )
    parser.add_argument(
        "--baudrate",
        type=integer_in(0, 10_000_000),
        default=0,
        help="serial: hold answers back as a line of this speed would (0: answer at once)",
    )


def _add_operator_options(parser: argparse.ArgumentParser) -> None:
    """The simulated operator: the seats visited, the poses, the times, the motion's seed and
    the faults (dests as ``acquire --simulate``'s, read by :func:`simulator_settings`)."""
    parser.add_argument("--seats", default="A", help="seats the operator visits in turn (A,B,..)")
    parser.add_argument(
        "--poses-per-seat",
        type=integer_in(1, MAX_POSES_PER_SEAT),
        default=DEFAULT.poses_per_seat,
        help=f"the operator's poses in each seat (default {DEFAULT.poses_per_seat})",
    )
    operator_s = number_in(0.0, 60.0)
    times = (("--move-s", "move"), ("--hold-s", "hold"), ("--transit-s", "seat-to-seat"))
    for option, what in times:
        field = option[2:].replace("-", "_")  # the dest of acquire's --sim-move-s, ...
        default = getattr(DEFAULT, field)
        parser.add_argument(
            option,
            dest=f"sim_{field}",
            type=operator_s,
            default=default,
            help=f"operator: {what} time ({default:g})",
        )
    parser.add_argument(
        "--seed", dest="sim_seed", type=seed_type, default=DEFAULT.seed, help="seed of the motion"
    )
    parser.add_argument(
        "--faults", dest="sim_faults", type=file_path, metavar="FILE", help="fault schedule (TOML)"
    )


def run(args: argparse.Namespace, events: JobEvents) -> int:
    from armcal.sim_fixtures.device import serve

    settings = replace(  # the options acquire --simulate shares, and this command's own
        simulator_settings(args),
        seats=seat_names(args.seats),
        poses_per_seat=args.poses_per_seat,
        profile_path=args.profile,
        counts_per_rev=args.counts_per_rev,
        interface=args.interface,
        channel=args.channel,
        baudrate=args.baudrate,
        duration_s=args.duration_s,
    )
    return serve(settings)
