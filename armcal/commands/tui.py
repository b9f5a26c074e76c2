"""``armcal tui``: the technician's screen while wiring up and calibrating an arm.

Three screens: live (l) joint angles, encoder status, tip and faults; capture (c) the poses,
with prompts, counts, the live single-point error and duplicate rejections (Enter: probe
seated, n: next seat); identify (i) in the background (r: run, x: cancel), then the report and
the parameter file. The options are ``armcal calibrate``'s, which does the same headless; the
journal (default next to ``--out``) is shared, so either can continue the other's session.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from armcal import api
from armcal.acquisition.capture import CaptureSettings
from armcal.base import exit_status
from armcal.base.errors import ConfigError
from armcal.base.outputs import CommandFiles
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference
from armcal.commands.acquire import (
    acquire_inputs,
    add_acquire_options,
    add_guidance_options,
    add_reidentify_option,
    capture_settings,
    encoder_source,
    simulator_settings,
)
from armcal.commands.common import (
    add_tolerance_options,
    file_path,
    lengths_dict,
    parse_length,
    profile_from,
    seat_names,
    tolerances_from,
)
from armcal.commands.output_options import outputs_from
from armcal.commands.solve import add_identify_options, identify_options
from armcal.records import locate

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents
    from armcal.tui.session import Session, VerifyPlan

#: The statuses of an app ended by a signal or by ``q`` mid-capture: the journal is kept.
INTERRUPTED = {
    exit_status.INTERRUPTED: "interrupted",
    exit_status.HUNG_UP: "hung up (SIGHUP)",
    exit_status.TERMINATED: "terminated (SIGTERM)",
}


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    add_acquire_options(parser, journal_required=False)
    add_guidance_options(parser)
    add_reidentify_option(parser)
    add_identify_options(parser)
    parser.add_argument(
        "--params",
        type=file_path,
        metavar="FILE",
        help="parameter file of the live tip and single-point error (default: nominal)",
    )
    add_tolerance_options(parser)
    parser.add_argument(
        "--db",
        type=file_path,
        metavar="PATH",
        help="records database (default $ARMCAL_DB, else $XDG_DATA_HOME/armcal/records.sqlite)",
    )
    parser.add_argument(
        "--out",
        default="params.toml",
        type=file_path,
        metavar="params.toml",
        help="parameter file the identify screen writes (default params.toml)",
    )
    parser.add_argument(
        "--verify-seats",
        default="V1,V2",
        metavar="V1,V2",
        help="seats of the verification the result card offers, ones the fit did not use "
        "(default V1,V2)",
    )
    parser.add_argument(
        "--verify-length",
        metavar="V1-V2=MM",
        action="append",
        default=[],
        type=parse_length,
        help="a bar of the verification (with --simulate: placed so); repeatable",
    )
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    outputs = {"--journal": args.journal or api.default_journal(args.out), "--out": args.out}
    return CommandFiles(outputs, acquire_inputs(args) | {"--params": args.params})


def display_parameters(args: argparse.Namespace, profile: ArmProfile) -> np.ndarray:
    """``--params`` (refused when it is another arm's), else the profile's nominal."""
    if not args.params:
        return profile.nominal
    found = read_parameter_file(args.params)
    if found.arm_name != profile.name:
        raise ConfigError(f"{args.params} is for arm {found.arm_name!r}, not {profile.name!r}")
    return found.parameters


def source_argv(args: argparse.Namespace) -> list[str]:
    """The options that name this run's encoders (and profile), as another command takes them."""
    argv = [] if args.profile is None else ["--profile", str(args.profile)]
    if args.simulate:
        argv.append("--simulate")
        if args.transport:
            argv += ["--transport", args.transport]
        return [*argv, "--sim-seed", str(args.sim_seed)]
    if args.config:
        return [*argv, "--config", str(args.config)]
    argv += ["--transport", args.transport]
    named = {"--interface": args.interface, "--channel": args.channel, "--port": args.port}
    if args.transport == "serial":
        named |= {"--baudrate": args.baudrate, "--parity": args.parity}
    named["--counts-per-rev"] = args.counts_per_rev
    return argv + [x for k, v in named.items() if v is not None for x in (k, str(v))]


def verify_plan(args: argparse.Namespace, capture: CaptureSettings) -> VerifyPlan:
    """The verification the result card offers: ``--verify-seats`` (10 poses each, as
    ``armcal verify``), ``--verify-length`` bars between them.

    :raises ConfigError: a bar naming a seat that is not a verification seat, or a seat that
        is also a calibration seat (the verification would not be independent).
    """
    from armcal.tui.session import VerifyPlan  # the screens load textual: not for --help

    seats = seat_names(args.verify_seats)
    shared = [s for s in seats if s in capture.seats]
    if shared:
        raise ConfigError(
            f"--verify-seats names seat {shared[0]}, which the calibration captures "
            f"(--seats {','.join(capture.seats)}): verify at seats the fit did not use"
        )
    bars = lengths_dict(args.verify_length)
    for a, b in bars:
        missing = [s for s in (a, b) if s not in seats]
        if missing:
            raise ConfigError(
                f"--verify-length {a}-{b} names seat {missing[0]}, which --verify-seats "
                f"{','.join(seats)} does not have"
            )
    lengths = tuple(LengthReference(a, b, mm) for (a, b), mm in bars.items())
    # exactly 10 poses a seat: a guided calibration's max_poses would keep it capturing on
    verify = dataclasses.replace(capture, seats=seats, poses_per_seat=10, max_poses=None)
    return VerifyPlan(verify, lengths)


def verify_argv(args: argparse.Namespace, plan: VerifyPlan) -> tuple[str, ...]:
    """``armcal verify``'s options for the result card's next command (all but ``--params``):
    the same encoders, the records database the calibration went to (so the verification is
    recorded linked to it), the tolerances, the verification's seats and bars."""
    # the database by name, the default one too (a PostgreSQL URL without its password)
    seats = ",".join(plan.capture.seats)
    argv = [*source_argv(args), "--db", str(locate(args.db)), "--seats", seats]
    argv += [x for ref in plan.lengths for x in ("--length", f"{ref.label()}={ref.length_mm:g}")]
    if args.tol_point_mm is not None:
        argv += ["--tol-point-mm", f"{args.tol_point_mm:g}"]
    if args.tol_length_mm is not None:
        argv += ["--tol-length-mm", f"{args.tol_length_mm:g}"]
    return tuple(argv)


def run(args: argparse.Namespace, events: JobEvents) -> int:
    from armcal.tui.session import Session  # the screens load textual: not for --help

    profile = profile_from(args)
    lengths, identify_settings = identify_options(args)
    settings = capture_settings(args)
    api.check_capture_plan(settings, identify_settings)
    display = display_parameters(args, profile)
    verification = verify_plan(args, settings)
    journal_path = Path(args.journal or api.default_journal(args.out))
    # before the screen opens: a --db that cannot be written refused, the default warned of
    outputs = outputs_from(args, args.out)
    # decided once: a finished session is refused (exit 2, naming the choices) before the
    # encoders are set up and the screen opens; an old journal archived only once they are
    plan = api.plan_session(
        journal_path, settings, profile, new_session=args.new_session, reidentify=args.reidentify
    )
    # the simulated operator knows the verification's seats and bars too
    served = dataclasses.replace(settings, seats=settings.seats + verification.capture.seats)
    simulator = simulator_settings(args)
    simulator = dataclasses.replace(
        simulator,
        lengths_mm=simulator.lengths_mm
        + tuple((r.first, r.second, r.length_mm) for r in verification.lengths),
    )
    with encoder_source(args, served if args.simulate else settings, profile, simulator) as source:
        session = Session(
            source=source,
            profile=profile,
            display_params=display,
            display_basis="nominal" if not args.params else Path(args.params).name,
            capture=settings,
            plan=plan.begin(),  # the encoders are ready: a new session's old journal archived
            lengths=lengths,
            identify=identify_settings,
            out_path=Path(args.out),
            tolerances=tolerances_from(args, profile),
            target_um=args.target_um,
            db=args.db,
            record=outputs.outputs.record,
            verify_argv=verify_argv(args, verification),
            verification=verification,
        )
        status = launch(session) or exit_status.DONE
    if status in INTERRUPTED:
        print(
            f"armcal tui: {INTERRUPTED[status]}; the journal {journal_path} keeps the poses: "
            "run the same command again to resume",
            file=sys.stderr,
        )
    return status


def launch(session: Session) -> int:
    """Run the app until the technician quits; its exit status (the command line's). The
    hardware that never answered raises its :class:`NoAnswerError` (exit 3, said as every
    command says it). Tests replace this."""
    from multiprocessing import resource_tracker

    from armcal.tui.app import ArmcalApp

    # the guided capture's forecast process is spawned from inside the app, whose stderr has no
    # file descriptor; multiprocessing's resource tracker needs one when it first starts
    resource_tracker.ensure_running()
    app = ArmcalApp(session)
    app.run()
    if app.no_answer is not None:
        raise app.no_answer
    return app.return_code or exit_status.DONE
