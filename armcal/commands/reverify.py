"""``armcal reverify``: the ISO 10360-12 reverification of a parameter file (docs/iso10360.md).

Guided as the cone capture is: each surface point of the reference sphere (at each of its
positions), each point of each named articulation for L_Dia and each end of the length standard
at each placement and repetition is prompted, and taken when the probe is still. P_Size, P_Form,
L_Dia and E_Uni are computed with the parameters under test and judged against their MPEs under
the decision rule given; each is PASS or FAIL with its U (k = 2). Exit status 0 when every
figure passes, 1 when one fails, 2 for bad input (a diameter of 0, points that do not fix a
sphere, a gross length error: nothing is written). The encoders: ``--config FILE`` or
``--transport ...`` as ``acquire`` takes them (a real arm needs its artefacts' certificates),
or ``--simulate``: the simulated arm (the one
``calibrate --simulate`` calibrates, same ``--seed``) probes the simulated artefacts, whose
certificates are then the defaults.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from armcal.acquisition.probing import Counts, ProbeSettings
from armcal.api.sources import Source, hardware_source
from armcal.base import exit_status
from armcal.base.clock import MAX_INTERVAL_DAYS
from armcal.base.errors import ConfigError
from armcal.base.jsonvalues import finite
from armcal.base.outputs import CommandFiles
from armcal.calib import iso10360 as iso
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.profile import ArmProfile
from armcal.commands.common import (
    add_profile_option,
    decimal,
    file_path,
    integer_in,
    profile_from,
)
from armcal.commands.output_options import (
    add_events_option,
    operator_name,
    report_stream,
)
from armcal.commands.source_options import add_source_options, source_config
from armcal.events import Emitter
from armcal.records import check_writable

if TYPE_CHECKING:
    import numpy as np

    from armcal.api.reverification import Reverified, Specification, Sphere
    from armcal.commands.job_events import JobEvents

#: The MPE options, by figure.
MPE_OPTIONS = {
    "p_size": "--mpe-p-size-um",
    "p_form": "--mpe-p-form-um",
    "l_dia": "--mpe-l-dia-um",
    "e_uni": "--mpe-e-uni-um",
}
COUNT_OPTIONS = {
    "sphere_points": ("--sphere-points", "surface points per sphere position"),
    "sphere_positions": ("--sphere-positions", "positions of the sphere (1 or 2)"),
    "articulation_points": ("--articulation-points", "points per articulation (L_Dia)"),
    "articulations": ("--articulations", "articulations (L_Dia, at most 5)"),
    "length_placements": ("--length-placements", "placements of the length standard (E_Uni)"),
    "length_repetitions": ("--length-repetitions", "repetitions per placement (E_Uni)"),
}


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    parser.add_argument("--params", required=True, type=file_path, metavar="params.toml")
    add_profile_option(parser)
    add_source_options(parser, required=False)
    parser.add_argument("--simulate", action="store_true", help="the simulated arm and artefacts")
    parser.add_argument("--seed", type=int, default=0, help="the simulated arm's seed")
    for key, option in MPE_OPTIONS.items():
        parser.add_argument(
            option, type=decimal, dest=f"mpe_{key}_um", help=f"MPE of {iso.NAMES[key]}"
        )
    parser.add_argument("--decision-rule", choices=iso.DECISION_RULES)
    parser.add_argument("--sphere-diameter-mm", type=decimal, help="calibrated diameter")
    parser.add_argument("--sphere-u-um", type=decimal, help="its U (k = 2)")
    parser.add_argument("--sphere-form-um", type=decimal, help="its calibrated form")
    parser.add_argument("--sphere-id", help="its identity (serial, certificate)")
    parser.add_argument("--sphere-calibrated", metavar="YYYY-MM-DD")
    parser.add_argument("--probe-diameter-mm", type=decimal, help="from its qualification")
    parser.add_argument("--length-mm", type=decimal, help="the standard's length at 20 deg C")
    parser.add_argument("--length-u-um", type=decimal, help="its U (k = 2)")
    parser.add_argument("--expansion-per-k", type=decimal, help="its expansion coefficient")
    parser.add_argument("--standard-id", help="its identity")
    parser.add_argument("--standard-calibrated", metavar="YYYY-MM-DD")
    parser.add_argument("--temperature", type=decimal, default=iso.REFERENCE_TEMPERATURE_C)
    parser.add_argument("--gross-error-mm", type=decimal, default=iso.GROSS_LENGTH_ERROR_MM)
    for key, (option, text) in COUNT_OPTIONS.items():
        default = getattr(Counts(), key)
        parser.add_argument(option, type=int, default=default, dest=key, help=f"{text}")
    parser.add_argument("--report", type=file_path, metavar="DIR", help="folder for report.json")
    parser.add_argument("--today", metavar="YYYY-MM-DD", help="for artefact due dates")
    parser.add_argument("--db", metavar="PATH|URL", help="the records database (as verify's)")
    parser.add_argument("--no-record", action="store_true", help="record nothing")
    parser.add_argument("--operator", type=operator_name, metavar="NAME", help="who probed")
    parser.add_argument(
        "--interval-days",
        type=integer_in(1, MAX_INTERVAL_DAYS),
        help="the next reverification is due this many days on",
    )
    add_events_option(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    inputs = {"--params": args.params, "--profile": args.profile, "--config": args.config}
    return CommandFiles({}, inputs)


def specification_from(args: argparse.Namespace) -> Specification:
    """The specification: the options, over the simulated certificates with ``--simulate``.

    :raises ConfigError: an artefact option missing on a real arm, or a bad value.
    """
    base = _base_specification(args, _mpe_from(args))
    return dataclasses.replace(
        base,
        sphere=_sphere_from(args, base.sphere),
        standard=_standard_from(args, base.standard),
        **given(probe_diameter_mm=args.probe_diameter_mm),
        rule=args.decision_rule or "simple",
        counts=Counts(**{key: getattr(args, key) for key in COUNT_OPTIONS}),
        temperature_c=args.temperature,
        gross_error_mm=args.gross_error_mm,
    )


def _mpe_from(args: argparse.Namespace) -> dict[str, float]:
    """The MPE of each figure, by figure.

    :raises ConfigError: one is given neither by an option nor by the profile.
    """
    missing_mpe = [o for key, o in MPE_OPTIONS.items() if getattr(args, f"mpe_{key}_um") is None]
    if missing_mpe:
        raise ConfigError(
            f"no MPE for {', '.join(missing_mpe)}: give the options or the profile's "
            "[specification] section (docs/iso10360.md)"
        )
    return {key: getattr(args, f"mpe_{key}_um") for key in MPE_OPTIONS}


def _base_specification(args: argparse.Namespace, mpe: dict[str, float]) -> Specification:
    """The simulated artefacts' certificates with ``--simulate``; else the options' artefacts.

    :raises ConfigError: a real arm's artefact option missing.
    """
    from armcal.api.reverification import Specification, Sphere, simulated_specification

    if args.simulate:
        return simulated_specification(mpe)
    needed = {
        "--sphere-diameter-mm": args.sphere_diameter_mm,
        "--sphere-u-um": args.sphere_u_um,
        "--probe-diameter-mm": args.probe_diameter_mm,
        "--length-mm": args.length_mm,
        "--length-u-um": args.length_u_um,
    }
    missing = [name for name, value in needed.items() if value is None]
    if missing:
        raise ConfigError(f"a reverification of a real arm needs {', '.join(missing)}")
    return Specification(
        Sphere(args.sphere_diameter_mm, args.sphere_u_um),
        args.probe_diameter_mm,
        iso.LengthStandard({"L": args.length_mm}, args.length_u_um),
        mpe,
    )


def _sphere_from(args: argparse.Namespace, base: Sphere) -> Sphere:
    """The reference sphere: ``base`` with the sphere options given."""
    return dataclasses.replace(
        base,
        **given(
            diameter_mm=args.sphere_diameter_mm,
            u_um=args.sphere_u_um,
            form_um=args.sphere_form_um,
            identity=args.sphere_id,
            calibrated=args.sphere_calibrated,
        ),
    )


def _standard_from(args: argparse.Namespace, base: iso.LengthStandard) -> iso.LengthStandard:
    """The length standard: ``base`` with the length options given (``--length-mm`` for each
    of its lengths)."""
    lengths = base.lengths_mm
    if args.length_mm is not None:
        lengths = {name: args.length_mm for name in lengths}
    return dataclasses.replace(
        base,
        lengths_mm=lengths,
        **given(
            uncertainty_um=args.length_u_um,
            expansion_per_k=args.expansion_per_k,
            identity=args.standard_id,
            calibrated=args.standard_calibrated,
        ),
    )


@contextlib.contextmanager
def probing_source(args: argparse.Namespace, profile: ArmProfile) -> Iterator[Source]:
    """The options' encoders, or with ``--simulate`` the simulated arm probing its artefacts."""
    from armcal.api.reverification import simulated_probing_source

    if args.simulate:
        with simulated_probing_source(profile, seed=args.seed) as source:
            yield source
        return
    backend, kwargs = source_config(args)
    described = f"{backend} from {args.config}" if args.config else None
    with hardware_source(backend, kwargs, described) as source:
        yield source


def with_profile(args: argparse.Namespace, section: dict[str, Any]) -> None:
    """Fill the options not given from the profile's [specification] section (checked when
    the profile was read: :func:`armcal.calib.iso10360.check_specification`)."""
    for key, value in section.items():
        if getattr(args, key) is None:
            setattr(args, key, value)


def given(**values: Any) -> dict[str, Any]:
    """The options given (not None)."""
    return {key: value for key, value in values.items() if value is not None}


def run(args: argparse.Namespace, events: JobEvents) -> int:
    from armcal.api.reverification import specification_section

    _refuse_conflicts(args)
    emitter = Emitter(None, "reverify") if args.json else events.start()
    profile = profile_from(args)
    with_profile(args, specification_section(profile))
    spec = specification_from(args)
    if not args.no_record:
        check_writable(args.db)
    params = read_parameter_file(args.params)
    if params.arm_name != profile.name:
        raise ConfigError(f"{args.params} is of arm {params.arm_name!r}, not {profile.name!r}")
    done = _probe(args, profile, params.parameters, spec, emitter)
    record_id = None if args.no_record else _record(args, done, params.parameters, profile)
    _print_reverified(args, done, record_id)
    return exit_status.DONE if done.passed else exit_status.VERIFICATION_FAILED


def _refuse_conflicts(args: argparse.Namespace) -> None:
    """Options that cannot go together, refused before the job's events begin.

    :raises ConfigError: naming the clash.
    """
    if args.json and args.events == "json":
        raise ConfigError("--json and --events json both write to stdout: choose one")
    if args.simulate and (args.config or args.transport):
        raise ConfigError("--simulate makes its own encoders; it takes no --config or --transport")
    if not args.simulate and not (args.config or args.transport):
        raise ConfigError("give the encoders (--config FILE or --transport ...), or --simulate")


def _probe(
    args: argparse.Namespace,
    profile: ArmProfile,
    parameters: np.ndarray,
    spec: Specification,
    emitter: Emitter,
) -> Reverified:
    """Probe the artefacts with the options' encoders and judge the figures."""
    from armcal.api.context import JobContext
    from armcal.api.reverification import calibration_record, reverify

    with probing_source(args, profile) as source:
        return reverify(
            parameters,
            source,
            spec,
            report_dir=args.report,
            settings=ProbeSettings(),
            job=JobContext(emitter),
            today=args.today,
            header={
                "arm": profile.name,
                "parameter_file": str(Path(args.params).absolute()),
                "operator": args.operator,
                "simulated": args.simulate,
                "calibration_record": None
                if args.no_record
                else calibration_record(args.params, args.db),
            },
        )


def _record(
    args: argparse.Namespace, done: Reverified, parameters: np.ndarray, profile: ArmProfile
) -> int:
    """Record the reverification in the records database; its id."""
    from armcal.api.reverification import record_reverification

    return record_reverification(
        done,
        args.params,
        parameters,
        profile.name,
        db=args.db,
        operator=args.operator,
        simulated=args.simulate,
        interval_days=args.interval_days,
    )


def _print_reverified(args: argparse.Namespace, done: Reverified, record_id: int | None) -> None:
    """The result: one JSON object with ``--json``, else its lines and where it was kept."""
    if args.json:
        json.dump(finite(done.to_dict() | {"record_id": record_id}), sys.stdout)
        print()
        return
    lines = done.lines()
    if done.report_file is not None:
        lines.append(f"report: {done.report_file}")
    if record_id is not None:
        lines.append(f"recorded as reverification {record_id}")
    print("\n".join(lines), file=report_stream(args))
