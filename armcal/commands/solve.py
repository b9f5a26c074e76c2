"""``armcal solve``: identify the arm's parameters from a pose file and write the parameter file."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from armcal import api
from armcal.base import exit_status
from armcal.base.errors import ConfigError
from armcal.base.figures import figure
from armcal.base.outputs import CommandFiles
from armcal.calib.algorithms import ALGORITHMS
from armcal.calib.residuals import LengthReference
from armcal.calib.swarm import SwarmSettings
from armcal.calib.volume import COVERAGE, parse_volume
from armcal.commands.common import (
    add_length_option,
    add_profile_option,
    add_tolerance_options,
    file_path,
    integer_in,
    lengths_dict,
    number_in,
    print_json,
    profile_from,
    seed_type,
    tolerances_from,
)
from armcal.commands.output_options import (
    add_output_options,
    add_write_failed_option,
    outputs_from,
    records_file,
)
from armcal.events import Emitter

if TYPE_CHECKING:
    from armcal.api import CalibrationResult, Finished, IdentifySettings
    from armcal.commands.job_events import JobEvents


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    parser.add_argument("poses", type=file_path, metavar="POSES.csv", help="pose file")
    add_profile_option(parser)
    add_identify_options(parser)
    add_tolerance_options(parser)
    parser.add_argument(
        "--out", type=file_path, metavar="params.toml", help="parameter file to write"
    )
    add_write_failed_option(parser)
    add_output_options(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    inputs = {"POSES.csv": args.poses, "--profile": args.profile}
    return CommandFiles({"--out": args.out}, inputs, records_file(args))


def add_identify_options(parser: argparse.ArgumentParser) -> None:
    """``--algo``, ``--length``, ``--seed``, ``--iterations``, ``--holdout``, ``--coverage``,
    ``--volume``."""
    parser.add_argument(
        "--algo",
        choices=ALGORITHMS,
        default="mcso+lm",
        help="identification algorithm (default mcso+lm)",
    )
    add_length_option(parser, "seats A and B are MM apart (a bar); repeatable")
    parser.add_argument("--seed", type=seed_type, default=0, help="seed of the split and the swarm")
    parser.add_argument(
        "--iterations",
        type=integer_in(1, 10_000_000),
        default=SwarmSettings.iterations,
        help="swarm iterations (default 5000)",
    )
    parser.add_argument(
        "--holdout",
        type=number_in(0.0, 0.5, zero=True),
        default=0.25,
        help="fraction of each seat's poses held out for validation (0 to 0.5)",
    )
    parser.add_argument(
        "--coverage",
        type=number_in(0.5, 0.999),
        default=COVERAGE,
        help="coverage of the predicted accuracy's upper bounds (default 0.95)",
    )
    parser.add_argument(
        "--volume",
        type=volume_type,
        metavar="VOLUME",
        help="where the predicted accuracy is claimed (mm, base frame): 'reach' (default, "
        "or the profile's), 'box:X0,Y0,Z0,X1,Y1,Z1' or 'shell:CX,CY,CZ,R0,R1'",
    )


def identify_options(
    args: argparse.Namespace,
) -> tuple[tuple[LengthReference, ...], IdentifySettings]:
    """The length references and identification settings the options ask for."""
    lengths = tuple(LengthReference(a, b, mm) for (a, b), mm in lengths_dict(args.length).items())
    settings = api.IdentifySettings(
        algorithm=args.algo,
        seed=args.seed,
        holdout_fraction=args.holdout,
        swarm=SwarmSettings(iterations=args.iterations),
        coverage=args.coverage,
    )
    return lengths, settings


def volume_type(text: str) -> str:
    """``--volume``: checked here, kept as its text (the profile carries it on)."""
    try:
        return parse_volume(text).text()
    except ConfigError as err:
        raise argparse.ArgumentTypeError(str(err)) from err


def run(args: argparse.Namespace, events: JobEvents) -> int:
    profile = profile_from(args)
    lengths, settings = identify_options(args)
    emitter = Emitter(None, "solve") if args.json else events.start()
    outputs = outputs_from(args, args.out) if args.out or args.report else None
    done = api.solve(
        args.poses,
        profile,
        lengths=lengths,
        settings=settings,
        outputs=outputs,
        tolerances=tolerances_from(args, profile),
        job=api.JobContext(emitter),
    )
    result, finished = done.identification, done.finished
    if args.json:
        verdict = done.verdict.to_dict()
        print_json(result.to_dict() | verdict | {"out": args.out} | _written(finished))
    else:
        print(summary(done.result, args.out, finished))
    return exit_status.DONE if done.verdict.passed else exit_status.CALIBRATION_FAILED


def _written(finished: Finished | None) -> dict:
    return {} if finished is None else {"written": finished.to_dict()}


def summary(judged: CalibrationResult, out: str | None, finished: Finished | None) -> str:
    """The human summary of a judged identification and what was written of it."""
    result, verdict = judged.identification, judged.verdict
    lines = [
        f"algorithm {result.algorithm}: {result.train_poses} training poses, "
        f"{result.holdout_poses} held out; {result.time_s:.2f} s"
    ]
    parts = [
        (f"{part} (training fit)", result.before[part], result.after[part]) for part in result.after
    ]
    parts.append(("all (written)", result.written["before"], result.written["after"]))
    for label, before, after in parts:
        ratio = before.objective_mm / after.objective_mm
        lines.append(
            f"{label}: F {before.objective_mm:.4f} mm -> {after.objective_mm:.4f} mm"
            f" ({ratio:.1f} x better)"
        )
        for b, a in zip(before.seats, after.seats, strict=True):
            lines.append(
                f"    seat {a.seat} ({a.poses} poses): mean E {b.error.mean:.4f} -> "
                f"{a.error.mean:.4f}, max E {b.error.max:.4f} -> {a.error.max:.4f}, "
                f"2 sigma {b.spat_2sigma_mm:.4f} -> {a.spat_2sigma_mm:.4f} mm"
            )
        for name, err in after.length_errors_mm.items():
            lines.append(
                f"    length {name}: error {figure(before.length_errors_mm[name] * 1000, '+.1f')}"
                f" um -> {figure(err * 1000, '+.2f')} um"
            )
    lines.append(f"held at nominal: {', '.join(result.held)}")
    lines.append(
        f"condition number {result.precision.condition_number:.0f}; "
        f"identified: " + ", ".join(f"{n} +/- {s:.2g}" for n, s in result.precision.std.items())
    )
    lines.append(result.accuracy.headline())
    if result.precision.correlated:
        pairs = ", ".join(f"{a}~{b} ({r:+.2f})" for a, b, r in result.precision.correlated[:6])
        lines.append(f"strongly correlated: {pairs}")
    lines += [f"note: {n}" for n in result.notes]
    written = out if finished is None else finished.parameter_file
    if written and (finished is None or finished.kept is None):
        lines.append(f"wrote {written}")
    if finished is not None:
        lines += finished.lines()
    lines.append(verdict.line())
    if not verdict.passed and written:
        kept = ""
        if finished is not None and finished.parameter_backup is not None:
            kept = f"; the previous file is {finished.parameter_backup}"
        if finished is not None and finished.kept is not None:
            kept = f"; the passing {finished.kept} is kept, --write-failed writes over it"
        lines.append(
            f"{written} is written but failed its tolerances: do not load it into the controller "
            f"(capture more poses, more seats or a bar, and calibrate again{kept})"
        )
    return "\n".join(lines)
