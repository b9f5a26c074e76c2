"""``armcal verify``: judge a parameter file at verification seats the fit did not use.

Captures poses in verification seats (calibrate's source options, ``--simulate`` included: the
simulated arm's verification seats are V1, V2 and V3, new positions no calibration seat uses)
into a verification journal, or reads them from a pose file (``--poses``), and reports the
ASME B89.4.22 figures: per seat the largest deviation from the mean point and 2 sigma, per bar
placement (``--length A-B=MM``) measured minus certified length. Exit status 0 when every figure
is within its tolerance, 1 when one is not, 2 for bad input (a parameter file of another arm, a
seat with too few poses, ...). With the fit's journal at hand (``--fit-journal``, default the
calibration journal next to the parameter file) a verification seat on a fit seat is named in a
warning.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

import numpy as np

from armcal import api
from armcal.acquisition.verification import outcome_lines
from armcal.base import exit_status
from armcal.base.errors import ConfigError
from armcal.base.outputs import CommandFiles
from armcal.calib.posedata import PoseData
from armcal.calib.posefile import read_poses
from armcal.calib.residuals import LengthReference
from armcal.commands.acquire import (
    acquire_inputs,
    add_acquire_options,
    capture_settings,
    encoder_source,
    listen_for_enter,
    print_acquired,
    telling_interrupt,
)
from armcal.commands.common import (
    add_length_option,
    add_tolerance_options,
    file_path,
    lengths_dict,
    print_json,
    profile_from,
    seat_names,
    tolerances_from,
)
from armcal.commands.output_options import (
    add_events_option,
    add_output_options,
    outputs_from,
    records_file,
    report_stream,
)
from armcal.events import Emitter

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    parser.add_argument(
        "--params", required=True, type=file_path, metavar="params.toml", help="file to verify"
    )
    parser.add_argument(
        "--poses", type=file_path, metavar="poses.csv", help="verification poses (no capture)"
    )
    add_acquire_options(parser, journal_required=False)
    parser.set_defaults(seats=None, poses_per_seat=10)  # None: V1,V2, or the pose file's
    add_length_option(parser, "seats A and B are the ends of a bar MM long; repeatable")
    parser.add_argument(
        "--fit-journal",
        type=file_path,
        metavar="FILE",
        help="the calibration's journal (default: the one next to --params, if there)",
    )
    add_tolerance_options(parser)
    add_output_options(parser)
    add_events_option(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    """Writes the verification journal (when capturing); reads the parameter file and more."""
    journal = None if args.poses else args.journal or api.default_verify_journal(args.params)
    inputs = {"--params": args.params, "--poses": args.poses, "--fit-journal": args.fit_journal}
    return CommandFiles({"--journal": journal}, acquire_inputs(args) | inputs, records_file(args))


#: The seats a verification captures when ``--seats`` is not given.
DEFAULT_SEATS = "V1,V2"


def poses_of_seats(args: argparse.Namespace) -> PoseData:
    """The ``--poses`` file's poses in exactly the ``--seats`` given (all, when not given):
    ``--seats X,Y`` verified whatever seats the file held, and recorded a PASS.

    :raises ConfigError: a seat the file lacks.
    """
    data = read_poses(args.poses)
    if args.seats is None:
        return data
    seats = seat_names(args.seats)
    missing = [seat for seat in seats if seat not in data.seat_names]
    if not seats or missing:
        raise ConfigError(
            f"--seats {args.seats}: {args.poses} has no poses in seat(s) {', '.join(missing)} "
            f"(its seats: {', '.join(data.seat_names)})"
        )
    return data.subset(np.flatnonzero(np.isin(data.seats, seats)))


def run(args: argparse.Namespace, events: JobEvents) -> int:
    if args.json and args.events == "json":
        raise ConfigError("--json and --events json both write to stdout: choose one")
    emitter = Emitter(None, "verify") if args.json else events.start()
    profile = profile_from(args)
    lengths = tuple(LengthReference(a, b, mm) for (a, b), mm in lengths_dict(args.length).items())
    tolerances = tolerances_from(args, profile)
    judged = {
        "lengths": lengths,
        "tolerances": tolerances,
        "fit_journal": args.fit_journal,
        "outputs": outputs_from(args, args.params),
    }
    if args.poses:
        if args.simulate or args.config or args.transport:
            raise ConfigError("--poses reads the verification poses from a file: no source")
        poses = poses_of_seats(args)
        done = api.verify(args.params, profile, poses=poses, job=api.JobContext(emitter), **judged)
    else:
        args.seats = args.seats or DEFAULT_SEATS
        capture = capture_settings(args)
        api.check_verification_plan(capture, lengths)
        journal = args.journal or api.default_verify_journal(args.params)
        plan = api.plan_session(  # a finished verification: refused before a simulator starts
            journal, capture, profile, new_session=args.new_session, verification=True
        )
        with (
            encoder_source(args, capture, profile) as source,
            telling_interrupt(journal),
        ):
            done = api.verify(
                args.params,
                profile,
                source=source,
                capture=capture,
                journal_path=plan,
                job=api.JobContext(
                    emitter, controls=None if capture.auto_seat else listen_for_enter
                ),
                **judged,
            )
        assert done.acquired is not None
        print_acquired(done.acquired, journal)
    if args.json:
        print_json(done.outcome.to_dict() | {"written": done.finished.to_dict()})
    else:
        lines = [*outcome_lines(done.outcome), *done.finished.lines()]
        print("\n".join(lines), file=report_stream(args))
    return exit_status.DONE if done.passed else exit_status.VERIFICATION_FAILED
