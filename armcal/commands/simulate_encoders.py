"""``armcal simulate-encoders``: six simulated encoders driven by an operator moving the arm.

The same program ``--simulate`` starts as a child process (:mod:`sim_fixtures.device`); started
by hand it prints the ``armcal encoders ...`` line that reads it.
"""

from __future__ import annotations

import argparse

from armcal.commands.common import add_length_option, add_profile_option, lengths_dict


def register(subparsers: argparse._SubParsersAction) -> None:
    from sim_fixtures.device import add_simulator_options

    parser = subparsers.add_parser(
        "simulate-encoders",
        help="simulate the arm's six encoders on a CAN bus or a Modbus pty",
        description="Six CiA 406 CAN nodes or a Modbus RTU line on a pty, running until "
        "stopped (Ctrl-C). The angles are those of a probe held in a cone while an operator "
        "moves the arm from seat to seat. Prints the armcal encoders command that reads them.",
    )
    add_simulator_options(parser)
    add_profile_option(parser)
    add_length_option(parser, "place seat B MM from seat A (a bar); repeatable")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sim_fixtures.device import serve

    return serve(args, lengths_dict(args.length))
