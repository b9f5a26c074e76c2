"""``armcal calibrate``: acquire poses in each seat, identify the parameters, write the parameters.

The acquisition is ``armcal acquire``'s (same options, same journal: a run stopped halfway
continues when given the same journal; the default journal sits next to ``--out``; a finished
session is refused unless ``--new-session`` archives it and captures anew or ``--reidentify``
identifies its poses again), the
identification and report ``armcal solve``'s. With ``--simulate`` the report ends with the
simulated arm's truth: F of the true parameters on the captured poses, the noise floor.
"""

from __future__ import annotations

import argparse
import contextlib
from typing import TYPE_CHECKING

from armcal import api
from armcal.base import exit_status
from armcal.base.errors import ConfigError
from armcal.base.outputs import CommandFiles
from armcal.commands.acquire import (
    acquire_inputs,
    add_acquire_options,
    add_guidance_options,
    add_reidentify_option,
    capture_settings,
    encoder_source,
    listen_for_enter,
    print_acquired,
    telling_interrupt,
)
from armcal.commands.common import (
    add_tolerance_options,
    file_path,
    profile_from,
    tolerances_from,
)
from armcal.commands.output_options import (
    add_events_option,
    add_output_options,
    add_write_failed_option,
    outputs_from,
    records_file,
    report_stream,
)
from armcal.commands.solve import add_identify_options, identify_options, summary

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    add_acquire_options(parser, journal_required=False)
    add_guidance_options(parser)
    add_identify_options(parser)
    add_tolerance_options(parser)
    parser.add_argument(
        "--out", required=True, type=file_path, metavar="params.toml", help="parameter file"
    )
    parser.add_argument(
        "--poses-out", type=file_path, metavar="poses.csv", help="also write the pose file"
    )
    add_reidentify_option(parser)
    add_write_failed_option(parser)
    add_output_options(parser)
    add_events_option(parser)
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    outputs = {"--journal": args.journal or api.default_journal(args.out), "--out": args.out}
    outputs |= {"--poses-out": args.poses_out}
    return CommandFiles(outputs, acquire_inputs(args), records_file(args))


def run(args: argparse.Namespace, events: JobEvents) -> int:
    profile = profile_from(args)
    lengths, settings = identify_options(args)
    emitter = events.start()
    capture = capture_settings(args)
    api.check_capture_plan(capture, settings)  # before a simulator starts
    for ref in lengths:
        missing = [s for s in (ref.first, ref.second) if s not in capture.seats]
        if missing:
            raise ConfigError(
                f"--length {ref.label()} names seat {missing[0]}, which --seats "
                f"{','.join(capture.seats)} does not capture"
            )
    outputs = outputs_from(args, args.out)  # before the work: can it be reported, recorded?
    journal = args.journal or api.default_journal(args.out)
    plan = api.plan_session(  # decided here, once: a finished session refused before a
        journal, capture, profile, new_session=args.new_session, reidentify=args.reidentify
    )  # simulator starts, an old journal archived only as the capture begins
    with contextlib.ExitStack() as stack:
        source = None  # --reidentify: nothing captured, no encoders opened
        if not args.reidentify:
            source = stack.enter_context(encoder_source(args, capture, profile))
            stack.enter_context(telling_interrupt(journal))
        done = api.calibrate(
            source,
            profile,
            capture,
            outputs,
            journal_path=plan,
            lengths=lengths,
            settings=settings,
            target_um=args.target_um,
            tolerances=tolerances_from(args, profile),
            poses_out=args.poses_out,
            job=api.JobContext(emitter, controls=None if capture.auto_seat else listen_for_enter),
        )
    print_acquired(done.acquired, journal)
    out = report_stream(args)
    print(summary(done.result, args.out, done.finished), file=out)
    floor_mm = done.truth_f_mm
    if floor_mm is not None:
        found_mm = done.identified_f_mm
        print(
            f"simulation: F of the true parameters on these {len(done.data)} poses "
            f"{floor_mm:.5f} mm "
            f"(the floor); identified {found_mm:.5f} mm ({found_mm / floor_mm:.2f} x the floor)",
            file=out,
        )
    return exit_status.DONE if done.verdict.passed else exit_status.CALIBRATION_FAILED
