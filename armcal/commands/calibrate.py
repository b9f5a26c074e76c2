"""``armcal calibrate``: acquire poses in each seat, identify the parameters, write the parameters.

The acquisition is ``armcal acquire``'s (same options, same journal: a run stopped halfway
continues when given the same journal; the default journal sits next to ``--out``), the
identification and report ``armcal solve``'s. With ``--simulate`` the report ends with the
simulated arm's truth: F of the true parameters on the captured poses, the noise floor.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from armcal import api
from armcal.acquisition.capture import CaptureSettings
from armcal.base.errors import ConfigError, IdentificationError
from armcal.base.outputs import CommandFiles
from armcal.calib.identify import IdentifySettings, check_pose_counts
from armcal.calib.objective import objective
from armcal.commands.acquire import (
    acquire,
    acquire_inputs,
    add_acquire_options,
    add_guidance_options,
    capture_settings,
    stopped_status,
)
from armcal.commands.common import file_path, profile_from
from armcal.commands.output_options import (
    add_events_option,
    add_output_options,
    job_emitter,
    outputs_from,
    report_stream,
)
from armcal.commands.solve import add_identify_options, identify_options, summary


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    add_acquire_options(parser, journal_required=False)
    add_guidance_options(parser)
    add_identify_options(parser)
    parser.add_argument(
        "--out", required=True, type=file_path, metavar="params.toml", help="parameter file"
    )
    parser.add_argument(
        "--poses-out", type=file_path, metavar="poses.csv", help="also write the pose file"
    )
    add_output_options(parser)
    add_events_option(parser)
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    outputs = {"--journal": args.journal or default_journal(args.out), "--out": args.out}
    return CommandFiles(outputs | {"--poses-out": args.poses_out}, acquire_inputs(args))


def default_journal(out: str) -> str:
    """``params.toml`` -> ``params.journal.json``, next to it."""
    return str(Path(out).with_suffix(".journal.json"))


def check_capture_plan(capture: CaptureSettings, identify: IdentifySettings) -> None:
    """Refuse, before the capture, a plan whose poses the identification would refuse."""
    plan = dict.fromkeys(capture.seats, capture.poses_per_seat)
    try:
        check_pose_counts(plan, identify.holdout_fraction)
    except IdentificationError as err:
        raise ConfigError(f"--seats/--poses-per-seat/--holdout: {err}") from None


def run(args: argparse.Namespace) -> int:
    profile = profile_from(args)
    lengths, settings = identify_options(args)
    emitter = job_emitter(args, "calibrate")
    check_capture_plan(capture_settings(args), settings)
    outputs = outputs_from(args, args.out)
    journal = args.journal or default_journal(args.out)
    done = acquire(args, profile, journal, emitter=emitter)
    if not done.result.complete:
        return stopped_status(done.result)
    data = done.data
    if args.poses_out:
        done.journal.export_poses(args.poses_out)
    result = api.identify(data, profile, lengths=lengths, settings=settings, emitter=emitter)
    finished = api.finish(
        result,
        data,
        profile,
        outputs,
        lengths=lengths,
        journal_path=journal,
        encoder_serials=done.encoder_serials,
        emitter=emitter,
    )
    out = report_stream(args)
    print(summary(result, args.out, finished), file=out)
    if done.truth is not None:
        floor_mm = float(objective(done.truth, data)[0])
        found_mm = float(objective(result.parameters, data)[0])
        print(
            f"simulation: F of the true parameters on these {len(data)} poses {floor_mm:.5f} mm "
            f"(the floor); identified {found_mm:.5f} mm ({found_mm / floor_mm:.2f} x the floor)",
            file=out,
        )
    return 0
