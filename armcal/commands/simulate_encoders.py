"""``armcal simulate-encoders``: six simulated encoders driven by an operator moving the arm.

The same program ``--simulate`` starts as a child process (:mod:`armcal.sim_fixtures.device`);
started by hand it prints the ``armcal encoders ...`` line that reads it.
"""

from __future__ import annotations

import argparse

from armcal.acquisition.capture import MAX_POSES_PER_SEAT
from armcal.commands.common import (
    add_length_option,
    add_profile_option,
    file_path,
    integer_in,
    lengths_dict,
    number_in,
    seed_type,
)
from armcal.drivers.config import MAX_COUNTS_PER_REV
from armcal.sim_fixtures.device import (
    OPERATOR_HOLD_S,
    OPERATOR_MOVE_S,
    OPERATOR_TRANSIT_S,
    SIM_COUNTS_PER_REV,
)


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Six CiA 406 CAN nodes or a Modbus RTU line on a pty, running until stopped (Ctrl-C). "
        "The angles are those of a probe held in a seat while an operator moves the arm from "
        "seat to seat. Prints the armcal encoders command that reads them."
    )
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
        default=SIM_COUNTS_PER_REV,
        help=f"resolution of every encoder (default {SIM_COUNTS_PER_REV})",
    )
    parser.add_argument(
        "--baudrate",
        type=integer_in(0, 10_000_000),
        default=0,
        help="serial: hold answers back as a line of this speed would (0: answer at once)",
    )
    parser.add_argument("--seats", default="A", help="seats the operator visits in turn (A,B,..)")
    parser.add_argument(
        "--poses-per-seat",
        type=integer_in(1, MAX_POSES_PER_SEAT),
        default=40,
        help="the operator's poses in each seat (default 40)",
    )
    operator_s = number_in(0.0, 60.0)
    parser.add_argument(
        "--move-s", type=operator_s, default=OPERATOR_MOVE_S, help="operator: move time"
    )
    parser.add_argument(
        "--hold-s", type=operator_s, default=OPERATOR_HOLD_S, help="operator: hold time"
    )
    parser.add_argument(
        "--transit-s", type=operator_s, default=OPERATOR_TRANSIT_S, help="operator: seat-to-seat"
    )
    parser.add_argument(
        "--seed", type=seed_type, default=0, help="seed of the simulated arm/motion"
    )
    parser.add_argument(
        "--faults", type=file_path, metavar="FILE", help="TOML fault schedule ([[fault]] steps)"
    )
    parser.add_argument(
        "--duration-s",
        type=number_in(0.0, 1e7),
        help="stop after this many seconds (default: until Ctrl-C)",
    )
    add_profile_option(parser)
    add_length_option(parser, "place seat B MM from seat A (a bar); repeatable")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from armcal.sim_fixtures.device import SimulatorSettings, serve

    settings = SimulatorSettings(
        transport=args.transport,
        seats=tuple(s.strip() for s in args.seats.split(",") if s.strip()),
        poses_per_seat=args.poses_per_seat,
        lengths_mm=tuple((a, b, mm) for (a, b), mm in lengths_dict(args.length).items()),
        profile_path=args.profile,
        seed=args.seed,
        move_s=args.move_s,
        hold_s=args.hold_s,
        transit_s=args.transit_s,
        faults_path=args.faults,
        counts_per_rev=args.counts_per_rev,
        interface=args.interface,
        channel=args.channel,
        baudrate=args.baudrate,
        duration_s=args.duration_s,
    )
    return serve(settings)
