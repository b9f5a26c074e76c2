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
from pathlib import Path

from armcal import api
from armcal.acquisition.verification import (
    check_plan,
    outcome_lines,
    parameters_for,
    record,
    verify_parameters,
)
from armcal.base import exit_status
from armcal.base.errors import ConfigError
from armcal.base.outputs import CommandFiles
from armcal.calib.plausibility import check_references
from armcal.calib.posefile import read_poses
from armcal.calib.residuals import LengthReference
from armcal.commands.acquire import (
    acquire,
    acquire_inputs,
    add_acquire_options,
    stopped_status,
)
from armcal.commands.calibrate import default_journal
from armcal.commands.common import (
    add_length_option,
    file_path,
    lengths_dict,
    number_in,
    print_json,
    profile_from,
)
from armcal.commands.output_options import (
    add_events_option,
    add_output_options,
    job_emitter,
    outputs_from,
    report_stream,
)
from armcal.commands.solve import finished_lines
from armcal.events import Emitter

#: Default maximum permissible errors (mm): a few times the simulated arm's seat noise.
TOL_POINT_MM = 0.025
TOL_LENGTH_MM = 0.025
#: A tolerance option: finite and positive (``inf`` or ``1e400`` passed any parameter file).
TOLERANCE_MM = number_in(0.0, 100.0)


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    parser.add_argument(
        "--params", required=True, type=file_path, metavar="params.toml", help="file to verify"
    )
    parser.add_argument(
        "--poses", type=file_path, metavar="poses.csv", help="verification poses (no capture)"
    )
    add_acquire_options(parser, journal_required=False)
    parser.set_defaults(seats="V1,V2", poses_per_seat=10)
    add_length_option(parser, "seats A and B are the ends of a bar MM long; repeatable")
    parser.add_argument(
        "--fit-journal",
        type=file_path,
        metavar="FILE",
        help="the calibration's journal (default: the one next to --params, if there)",
    )
    parser.add_argument(
        "--tol-point-mm",
        type=TOLERANCE_MM,
        default=TOL_POINT_MM,
        help=f"largest deviation allowed per seat (default {TOL_POINT_MM})",
    )
    parser.add_argument(
        "--tol-length-mm",
        type=TOLERANCE_MM,
        default=TOL_LENGTH_MM,
        help=f"largest length error allowed per bar placement (default {TOL_LENGTH_MM})",
    )
    add_output_options(parser)
    add_events_option(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    """Writes the verification journal (when capturing); reads the parameter file and more."""
    journal = None if args.poses else args.journal or default_verify_journal(args.params)
    inputs = {"--params": args.params, "--poses": args.poses, "--fit-journal": args.fit_journal}
    return CommandFiles({"--journal": journal}, acquire_inputs(args) | inputs)


def default_verify_journal(params: str) -> str:
    """``params.toml`` -> ``params.verify.json``, next to it."""
    return str(Path(params).with_suffix(".verify.json"))


def run(args: argparse.Namespace) -> int:
    if args.json and args.events == "json":
        raise ConfigError("--json and --events json both write to stdout: choose one")
    emitter = Emitter(None, "verify") if args.json else job_emitter(args, "verify")
    profile = profile_from(args)
    params = parameters_for(args.params, profile)
    lengths = tuple(LengthReference(a, b, mm) for (a, b), mm in lengths_dict(args.length).items())
    fit_journal = args.fit_journal
    if fit_journal is None and Path(default_journal(args.params)).exists():
        fit_journal = default_journal(args.params)
    outputs = outputs_from(args, args.params)
    journal, serials = None, None
    if args.poses:
        if args.simulate or args.config or args.transport:
            raise ConfigError("--poses reads the verification poses from a file: no source")
        data = read_poses(args.poses)
    else:
        seats = tuple(s.strip() for s in args.seats.split(",") if s.strip())
        check_plan(seats, args.poses_per_seat, lengths, args.tol_point_mm, args.tol_length_mm)
        journal_path = args.journal or default_verify_journal(args.params)
        done = acquire(
            args, profile, journal_path, emitter=emitter, display_params=params.parameters
        )
        if not done.result.complete:
            return stopped_status(done.result)
        journal, data, serials = done.journal, done.data, done.encoder_serials
    check_references(data, profile, lengths)  # a wrong bar is bad input, not a failed arm
    outcome = verify_parameters(
        args.params,
        params,
        data,
        lengths,
        tol_point_mm=args.tol_point_mm,
        tol_length_mm=args.tol_length_mm,
        fit_journal=fit_journal,
    )
    if journal is not None:
        record(journal, outcome)
    finished = api.finish_verification(
        outcome.verification.to_dict(),
        params.parameters,
        data,
        profile,
        outputs,
        journal_path=None if journal is None else journal.path,
        encoder_serials=serials,
        emitter=emitter,
    )
    if args.json:
        print_json(outcome.to_dict() | {"written": finished.to_dict()})
    else:
        lines = [*outcome_lines(outcome), *finished_lines(finished)]
        print("\n".join(lines), file=report_stream(args))
    return exit_status.DONE if outcome.verification.passed else exit_status.VERIFICATION_FAILED
