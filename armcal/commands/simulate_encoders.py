"""``armcal simulate-encoders``: six simulated encoders driven by an operator moving the arm."""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable

import numpy as np

from armcal.commands.common import file_path, integer_in, number_in, seed_type
from drivers.config import MAX_COUNTS_PER_REV
from sim_fixtures.faults import load_schedule


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "simulate-encoders",
        help="simulate the arm's six encoders on a CAN bus or a Modbus pty",
        description="Six CiA 406 CAN nodes or a Modbus RTU line on a pty, running until "
        "stopped (Ctrl-C). The angles are those of a probe held in a cone while an operator "
        "moves the arm.",
    )
    parser.add_argument("--transport", choices=("can", "serial"), required=True)
    parser.add_argument("--interface", default="socketcan", help="python-can interface (CAN)")
    parser.add_argument("--channel", default="vcan0", help="python-can channel (CAN)")
    parser.add_argument(
        "--counts-per-rev",
        type=integer_in(2, MAX_COUNTS_PER_REV),
        default=1 << 19,
        help="resolution of every encoder",
    )
    parser.add_argument(
        "--baudrate",
        type=integer_in(0, 10_000_000),
        default=0,
        help="serial: hold answers back as a line of this speed would (0: answer at once)",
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
    parser.set_defaults(func=run)


def _motion(seed: int) -> Callable[[float], np.ndarray]:
    """The operator motion, imported only when a simulator runs (it pulls in the arm model)."""
    from sim_fixtures.motion import operator_motion

    return operator_motion(seed)


def _wait(duration_s: float | None) -> None:
    """Block until the duration ends or Ctrl-C."""
    try:
        threading.Event().wait(duration_s)
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    if args.transport == "can":
        from sim_fixtures.can_encoders import ACTIONS, SimCanEncoders

        faults = load_schedule(args.faults, ACTIONS) if args.faults else []
        sim = SimCanEncoders(
            _motion(args.seed),
            interface=args.interface,
            channel=args.channel,
            counts_per_rev=args.counts_per_rev,
            faults=faults,
        )
        with sim:
            print(
                f"simulating 6 CiA 406 encoders, nodes {list(sim.nodes)}, on "
                f"{args.interface} {args.channel}; Ctrl-C stops",
                file=sys.stderr,
                flush=True,
            )
            _wait(args.duration_s)
        return 0
    from sim_fixtures.modbus_encoders import ACTIONS, PtyModbusServer, SimModbusLine

    faults = load_schedule(args.faults, ACTIONS) if args.faults else []
    line = SimModbusLine(
        _motion(args.seed),
        counts_per_rev=args.counts_per_rev,
        baudrate=args.baudrate or None,
        faults=faults,
    )
    with PtyModbusServer(line) as server:
        print(server.path, flush=True)
        print(
            f"simulating 6 Modbus RTU encoders, addresses {line.addresses}, position at "
            f"register {line.register} (32 bit), status at {line.status_offset}; "
            "a pty has no parity: open it with parity N; Ctrl-C stops",
            file=sys.stderr,
            flush=True,
        )
        _wait(args.duration_s)
    return 0
