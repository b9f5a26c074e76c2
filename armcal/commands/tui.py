"""``armcal tui``: the technician's screen while wiring up and calibrating an arm.

Three screens: live (l) joint angles, encoder status, tip and faults; capture (c) the poses,
with prompts, counts, the live single-point error and duplicate rejections (Enter: probe
seated, n: next seat); identify (i) in the background (r: run, x: cancel), then the report and
the parameter file. The options are ``armcal calibrate``'s, which does the same headless; the
journal (default next to ``--out``) is shared, so either can continue the other's session.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from armcal import api
from armcal.base.errors import ConfigError, NoAnswerError
from armcal.base.outputs import CommandFiles
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.profile import ArmProfile
from armcal.commands.acquire import (
    acquire_inputs,
    add_acquire_options,
    add_guidance_options,
    add_reidentify_option,
    capture_settings,
    encoder_source,
)
from armcal.commands.common import (
    add_tolerance_options,
    file_path,
    profile_from,
    tolerances_from,
)
from armcal.commands.output_options import outputs_from
from armcal.commands.solve import add_identify_options, identify_options

if TYPE_CHECKING:
    from armcal.tui.session import Session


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


def run(args: argparse.Namespace) -> int:
    from armcal.tui.session import Session  # the screens load textual: not for --help

    profile = profile_from(args)
    lengths, identify_settings = identify_options(args)
    settings = capture_settings(args)
    api.check_capture_plan(settings, identify_settings)
    display = display_parameters(args, profile)
    journal_path = Path(args.journal or api.default_journal(args.out))
    # before the screen opens: a --db that cannot be written refused, the default warned of
    outputs = outputs_from(args, args.out)
    # decided once: a finished session is refused (exit 2, naming the choices) before the
    # encoders are set up and the screen opens; an old journal archived only once they are
    plan = api.plan_session(
        journal_path, settings, profile, new_session=args.new_session, reidentify=args.reidentify
    )
    with encoder_source(args, settings, profile) as source:
        session = Session(
            source=source,
            profile=profile,
            display_params=display,
            capture=settings,
            plan=plan.begin(),  # the encoders are ready: a new session's old journal archived
            lengths=lengths,
            identify=identify_settings,
            out_path=Path(args.out),
            tolerances=tolerances_from(args, profile),
            target_um=args.target_um,
            db=args.db,
            record=outputs.record,
        )
        no_answer = launch(session)
    if no_answer is not None:  # exit 3, said as every command says it
        raise no_answer
    return 0


def launch(session: Session) -> NoAnswerError | None:
    """Run the app until the technician quits, or the hardware never answered: then its
    error (tests replace this)."""
    from multiprocessing import resource_tracker

    from armcal.tui.app import ArmcalApp

    # the guided capture's forecast process is spawned from inside the app, whose stderr has no
    # file descriptor; multiprocessing's resource tracker needs one when it first starts
    resource_tracker.ensure_running()
    app = ArmcalApp(session)
    app.run()
    return app.no_answer
