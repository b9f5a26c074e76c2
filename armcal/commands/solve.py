"""``armcal solve``: identify the arm's parameters from a pose file and write the parameter file."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from armcal.commands.common import (
    add_length_option,
    add_profile_option,
    file_path,
    integer_in,
    lengths_dict,
    number_in,
    print_json,
    profile_from,
    seed_type,
)
from armcal.outputs import CommandFiles
from calib.identify import ALGORITHMS, Identification, IdentifySettings, identify
from calib.paramfile import ParameterFile, write_parameter_file
from calib.posefile import read_poses
from calib.residuals import LengthReference
from calib.swarm import SwarmSettings


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "solve", help="identify the parameters from a pose file", description=__doc__
    )
    parser.add_argument("poses", type=file_path, metavar="POSES.csv", help="pose file")
    add_profile_option(parser)
    add_identify_options(parser)
    parser.add_argument(
        "--out", type=file_path, metavar="params.toml", help="parameter file to write"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    return CommandFiles({"--out": args.out}, {"POSES.csv": args.poses, "--profile": args.profile})


def add_identify_options(parser: argparse.ArgumentParser) -> None:
    """``--algo``, ``--length``, ``--seed``, ``--iterations``, ``--holdout``."""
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


def identify_options(
    args: argparse.Namespace,
) -> tuple[tuple[LengthReference, ...], IdentifySettings]:
    """The length references and identification settings the options ask for."""
    lengths = tuple(LengthReference(a, b, mm) for (a, b), mm in lengths_dict(args.length).items())
    settings = IdentifySettings(
        algorithm=args.algo,
        seed=args.seed,
        holdout_fraction=args.holdout,
        swarm=SwarmSettings(iterations=args.iterations),
    )
    return lengths, settings


def run(args: argparse.Namespace) -> int:
    profile = profile_from(args)
    data = read_poses(args.poses)
    lengths, settings = identify_options(args)
    progress = None if args.json else progress_printer()
    result = identify(data, profile, lengths=lengths, settings=settings, progress=progress)
    if args.out:
        write_parameter_file(args.out, parameter_file(result, profile.name, lengths))
    if args.json:
        print_json(result.to_dict() | {"out": args.out})
    else:
        print(summary(result, args.out))
    return 0


def parameter_file(
    result: Identification, arm_name: str, lengths: tuple[LengthReference, ...]
) -> ParameterFile:
    evaluation = result.after.get("holdout", result.after["train"])
    identification = {
        "algorithm": result.algorithm,
        "objective_before_mm": result.written["before"].objective_mm,
        "objective_after_mm": result.written["after"].objective_mm,
        "pose_count": result.train_poses + result.holdout_poses,
        "data_sha256": result.data_sha256,
        "held_fixed": result.held,
        "length_references_mm": {ref.label(): ref.length_mm for ref in lengths},
        "validation_objective_mm": evaluation.objective_mm,  # the training fit, held-out poses
        "excluded_poses": [p.row for p in result.screening.excluded],  # 1-based pose numbers
        "predicted_accuracy": result.accuracy.file_table(),
    }
    return ParameterFile(result.parameters, arm_name, identification)


def progress_printer() -> Callable[[str, int, float], None]:
    """Identification progress on stderr: each stage, then every 500 iterations."""
    last: dict[str, str | None] = {"stage": None}

    def show(stage: str, iteration: int, best_f: float) -> None:
        if stage != last["stage"] or iteration % 500 == 0:
            print(f"  {stage:>13} iteration {iteration:5d}  F = {best_f:.5f} mm", file=sys.stderr)
            last["stage"] = stage

    return show


def summary(result: Identification, out: str | None) -> str:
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
                f"    seat {a.cone} ({a.poses} poses): mean E {b.error.mean:.4f} -> "
                f"{a.error.mean:.4f}, max E {b.error.max:.4f} -> {a.error.max:.4f}, "
                f"2 sigma {b.spat_2sigma_mm:.4f} -> {a.spat_2sigma_mm:.4f} mm"
            )
        for name, err in after.length_errors_mm.items():
            lines.append(
                f"    length {name}: error {before.length_errors_mm[name] * 1000:+.1f} um ->"
                f" {err * 1000:+.2f} um"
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
    if out:
        lines.append(f"wrote {out}")
    return "\n".join(lines)
