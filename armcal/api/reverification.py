"""The ISO 10360-12 reverification of a parameter file: the guided probing, the figures, the
judgement and ``report.json`` (docs/iso10360.md).

The probing runs on any :class:`~armcal.api.sources.Source`; :func:`simulated_probing_source`
is the simulated arm probing the simulated artefacts (:mod:`armcal.sim_fixtures.probing`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from armcal import __version__
from armcal.acquisition.probing import (
    Counts,
    ProbeCapture,
    ProbedPoint,
    ProbeSettings,
    reverification_plan,
)
from armcal.api.context import JobContext
from armcal.api.sources import Source
from armcal.base import clock
from armcal.base.atomicfile import atomic_write_all
from armcal.base.clock import utc_now
from armcal.base.errors import Cancelled, ConfigError
from armcal.base.inputfiles import read_toml
from armcal.base.jsonvalues import finite
from armcal.calib import iso10360 as iso
from armcal.calib.kinematics import tip_points
from armcal.calib.profile import ArmProfile
from armcal.records import Record, Records
from armcal.report.reverification import certificate_files
from armcal.sim_fixtures import probing as sim
from armcal.sim_fixtures.arm import true_parameters

#: Samples read with no point taken before the capture gives up (at 100 Hz: 10 minutes).
MAX_SAMPLES_PER_POINT = 60_000


@dataclass(frozen=True)
class Sphere:
    """The reference sphere: calibrated diameter (mm), its U (k = 2) and form (um)."""

    diameter_mm: float
    u_um: float
    form_um: float = 0.5
    identity: str = ""
    calibrated: str = ""


@dataclass(frozen=True)
class Specification:
    """What the arm is judged against, and with which artefacts."""

    sphere: Sphere
    probe_diameter_mm: float
    standard: iso.LengthStandard
    mpe_um: dict[str, float]
    rule: str = "simple"
    counts: Counts = field(default_factory=Counts)
    temperature_c: float = iso.REFERENCE_TEMPERATURE_C
    temperature_u_k: float = 0.5
    gross_error_mm: float = iso.GROSS_LENGTH_ERROR_MM

    def __post_init__(self) -> None:
        iso.check_diameter(self.sphere.diameter_mm, "the reference sphere's diameter")
        iso.check_diameter(self.probe_diameter_mm, "the probe ball's diameter")
        iso.check_mpes(self.mpe_um)
        iso.check_rule(self.rule)
        for name, value in (
            ("the sphere's U", self.sphere.u_um),
            ("the standard's U", self.standard.uncertainty_um),
        ):
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} must be a number of um >= 0, got {value!r}")
        if not self.standard.lengths_mm or any(
            not (np.isfinite(v) and v > 0) for v in self.standard.lengths_mm.values()
        ):
            raise ConfigError(
                f"the standard's lengths must be positive: {self.standard.lengths_mm}"
            )

    def to_dict(self) -> dict:
        return {
            "sphere": vars(self.sphere),
            "probe_diameter_mm": self.probe_diameter_mm,
            "standard": vars(self.standard),
            "mpe_um": self.mpe_um,
            "rule": self.rule,
            "counts": vars(self.counts),
            "temperature_c": self.temperature_c,
            "temperature_u_k": self.temperature_u_k,
            "gross_error_mm": self.gross_error_mm,
        }


def simulated_specification(mpe_um: dict[str, float], **changes) -> Specification:
    """The simulated artefacts' certificates (sim_fixtures/probing.py) with these MPEs."""
    spec = Specification(
        Sphere(sim.SPHERE_DIAMETER_MM, 0.5, 0.3, "simulated sphere S-25", "2026-06-01"),
        sim.PROBE_DIAMETER_MM,
        iso.LengthStandard(
            dict(sim.STANDARD_LENGTHS_MM), 1.5, 11.5e-6, "simulated bar B-300", "2026-06-01"
        ),
        mpe_um,
    )
    return dataclasses.replace(spec, **changes)


@contextlib.contextmanager
def simulated_probing_source(
    profile: ArmProfile, *, seed: int = 0, truth: np.ndarray | None = None
) -> Iterator[Source]:
    """The seeded simulated arm (the truth of ``--simulate``'s arm of the same seed) probing the
    simulated sphere and length standard, as an encoder source."""
    x = true_parameters(profile, seed) if truth is None else np.asarray(truth, dtype=float)
    operator = sim.ProbingOperator(x, seed=seed)
    yield Source(
        "simulated-probing",
        {},
        "simulated arm probing its artefacts",
        x,
        (operator.instruct,),
        opener=lambda: sim.SimulatedProbingSource(operator),
    )


@dataclass(frozen=True)
class Reverified:
    """The figures, each judged, the points they came from, and where the report went."""

    figures: tuple[iso.Figure, ...]
    size_form: tuple[iso.SizeForm, ...]
    articulated: iso.Articulated
    lengths: tuple[iso.LengthError, ...]
    points: tuple[ProbedPoint, ...]
    centres_mm: np.ndarray
    specification: Specification
    report_file: Path | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        return all(f.passed for f in self.figures)

    @property
    def failed(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.figures if not f.passed)

    def lines(self) -> list[str]:
        rule = self.specification.rule
        out = [f"ISO 10360-12 reverification, decision rule: {rule_text(rule)}"]
        for f in self.figures:
            out.append(
                f"  {f.name:<7} {f.designation:<27} {f.value_um:+8.2f} um  MPE {f.mpe_um:g} um"
                f"  U {f.u_um:.2f} um (k=2)  {f.word}"
            )
        out += [f"warning: {w}" for w in self.warnings]
        verdict = "PASS" if self.passed else f"FAIL ({', '.join(self.failed)})"
        out.append(f"reverification {verdict}")
        return out

    def to_dict(self) -> dict:
        points = []
        for p, c in zip(self.points, self.centres_mm, strict=True):
            points.append(
                {
                    "test": p.prompt.test,
                    "group": p.prompt.group,
                    "index": p.prompt.index,
                    "end": p.prompt.end,
                    "readings_deg": p.readings_deg.tolist(),
                    "ball_centre_mm": c.tolist(),
                    "timestamp_s": p.timestamp_s,
                }
            )
        return {
            "kind": "reverification",
            "standard": "ISO 10360-12",
            "passed": self.passed,
            "failed": list(self.failed),
            "figures": [f.to_dict() for f in self.figures],
            "size_form": [
                {
                    "position": s.position,
                    "centre_mm": s.fit.centre_mm.tolist(),
                    "diameter_mm": s.diameter_mm,
                    "size_error_um": 1000.0 * s.size_error_mm,
                    "form_um": 1000.0 * s.form_mm,
                }
                for s in self.size_form
            ],
            "l_dia": {
                "articulations": list(self.articulated.articulations),
                "centres_mm": self.articulated.centres_mm.tolist(),
                "l_dia_um": 1000.0 * self.articulated.l_dia_mm,
            },
            "lengths": [
                {
                    "placement": e.placement,
                    "repetition": e.repetition,
                    "length": e.length,
                    "certified_mm": e.certified_mm,
                    "measured_mm": e.measured_mm,
                    "error_um": 1000.0 * e.error_mm,
                }
                for e in self.lengths
            ],
            "specification": self.specification.to_dict(),
            "warnings": list(self.warnings),
            "points": points,
        }


def rule_text(rule: str) -> str:
    if rule == "guard-band":
        return "guard band by U (ISO 14253-1): PASS when |figure| <= MPE - U"
    return "simple acceptance (ISO 14253-1 guard band of zero): PASS when |figure| <= MPE"


def probe(
    source: Source,
    plan,
    settings: ProbeSettings | None = None,
    job: JobContext | None = None,
) -> tuple[ProbedPoint, ...]:
    """Take one still point per prompt of ``plan`` from ``source``, telling its operators.

    :raises Cancelled: ``job.cancel`` was set: no point kept.
    """
    job = job or JobContext()
    emitter = job.emitter
    machine = ProbeCapture(plan, settings or ProbeSettings())
    told = None
    with contextlib.closing(source.open()) as encoders:
        encoders.open()
        idle = 0
        while not machine.done:
            if job.cancelled():
                raise Cancelled("reverification cancelled: nothing judged")
            prompt = machine.prompt
            if prompt is not told:
                told = prompt
                idle = 0
                assert prompt is not None
                emitter.emit(
                    "prompt", message=prompt.text, test=prompt.test, instruction=prompt.instruction
                )
                for tell in source.operators:
                    tell(prompt.instruction)
            point = machine.feed(encoders.read())
            idle += 1
            if point is not None:
                emitter.emit(
                    "probed",
                    test=point.prompt.test,
                    group=point.prompt.group,
                    index=point.prompt.index,
                    readings_deg=point.readings_deg.tolist(),
                )
            elif idle > MAX_SAMPLES_PER_POINT:
                raise ConfigError(f"no still point for: {told.text}" if told else "no point")
    return tuple(machine.points)


def figures_of(
    params: np.ndarray, points: tuple[ProbedPoint, ...], spec: Specification
) -> tuple[np.ndarray, tuple, iso.Articulated, tuple, tuple[iso.Figure, ...]]:
    """Ball centres with ``params``, and every figure, judged."""
    readings = np.array([p.readings_deg for p in points])
    centres = np.array(tip_points(np.asarray(params, dtype=float), readings)[0])
    tests = np.array([p.prompt.test for p in points])
    groups = np.array([p.prompt.group for p in points])
    size_form = tuple(
        iso.size_and_form(
            centres[(tests == "size") & (groups == g)],
            spec.sphere.diameter_mm,
            spec.probe_diameter_mm,
            g,
        )
        for g in dict.fromkeys(groups[tests == "size"])
    )
    art_names = list(dict.fromkeys(groups[tests == "ldia"]))
    articulated = iso.articulated_location(
        [centres[(tests == "ldia") & (groups == g)] for g in art_names], art_names
    )
    length_name = next(iter(spec.standard.lengths_mm))
    ends: dict[tuple[str, int], dict[str, np.ndarray]] = {}
    for p, c in zip(points, centres, strict=True):
        if p.prompt.test == "length":
            ends.setdefault((p.prompt.group, p.prompt.index), {})[p.prompt.end] = c
    measurements = [
        iso.LengthMeasurement(g, r, length_name, e["a"], e["b"]) for (g, r), e in ends.items()
    ]
    lengths = iso.length_errors(
        measurements, spec.standard, spec.temperature_c, spec.gross_error_mm
    )
    u = iso.Uncertainties(
        spec.sphere.u_um, spec.sphere.form_um, spec.standard.uncertainty_um, spec.temperature_u_k
    )
    figures = iso.judge(size_form, articulated, lengths, spec.standard, spec.mpe_um, u, spec.rule)
    return centres, size_form, articulated, lengths, figures


def reverify(
    params: np.ndarray,
    source: Source,
    spec: Specification,
    *,
    report_dir: str | Path | None = None,
    settings: ProbeSettings | None = None,
    job: JobContext | None = None,
    today: str | None = None,
    header: Mapping[str, Any] | None = None,
) -> Reverified:
    """Probe the reverification's points on ``source``, judge ``params`` (27,) on them, and
    write ``report.json``, ``report.html`` and ``report.pdf`` (the certificate) into
    ``report_dir`` (when given; ``header``: the arm, ``encoder_serials``, ``parameter_file``,
    ``operator``, ``simulated``, ``calibration_record`` for the certificate). Nothing is
    written when a figure cannot be computed (a named error). ``job``: its events, and its
    cancel between points (:class:`armcal.api.Cancelled`, nothing judged)."""
    job = job or JobContext()
    warnings = artefact_warnings(spec, today)
    for w in warnings:
        job.emitter.emit("warning", message=f"warning: {w}")
    plan = reverification_plan(spec.counts)
    points = probe(source, plan, settings, job)
    centres, size_form, articulated, lengths, figures = figures_of(params, points, spec)
    done = Reverified(
        figures, size_form, articulated, lengths, points, centres, spec, None, warnings
    )
    if report_dir is not None:
        path = write_report(done, report_dir, header or {})
        done = dataclasses.replace(done, report_file=path)
    for f in figures:
        job.emitter.emit("figure", **f.to_dict())
    job.emitter.emit("result", passed=done.passed, failed=list(done.failed))
    return done


def specification_section(profile: ArmProfile) -> dict[str, Any]:
    """The profile file's ``[specification]`` table (empty when it has none)."""
    if profile.source.startswith("builtin:"):
        name = profile.source.removeprefix("builtin:")
        ref = resources.files("armcal.calib.profiles") / f"{name}.toml"
        doc = tomllib.loads(ref.read_text())
    else:
        doc = read_toml(profile.source)
    section = doc.get("specification", {})
    if not isinstance(section, dict):
        raise ConfigError(f"{profile.source}: [specification] must be a table")
    return section


def write_report(done: Reverified, report_dir: str | Path, header: Mapping[str, Any]) -> Path:
    """report.json, report.html and report.pdf in ``report_dir``, all or none; returns
    report.json's path."""
    doc = done.to_dict()
    now = utc_now()
    digest = hashlib.sha256(json.dumps(doc["points"]).encode()).hexdigest()[:8]
    doc["header"] = {
        "arm": "",
        "encoder_serials": None,
        "simulated": False,
        **header,
        "date_utc": now,
        "certificate": f"RV-{now[:10].replace('-', '')}-{digest}",
        "software_version": __version__,
        "verdict": done.lines()[-1],
        "decision_rule": rule_text(done.specification.rule),
    }
    folder = Path(report_dir)
    folder.mkdir(parents=True, exist_ok=True)
    text = json.dumps(finite(doc), indent=1, allow_nan=False).encode() + b"\n"
    pages = certificate_files(doc)
    atomic_write_all(
        [(folder / "report.json", text, False)]
        + [(folder / name, data, False) for name, data in pages.items()]
    )
    return folder / "report.json"


def calibration_record(parameter_file: str | Path, db: str | Path | None) -> int | None:
    """The id of the calibration that wrote this parameter file (by its hash), if recorded."""
    sha = hashlib.sha256(Path(parameter_file).read_bytes()).hexdigest()
    with Records(db, create=False) as records:
        found = records.calibration_of(sha)
    return None if found is None else found.id


def record_reverification(
    done: Reverified,
    parameter_file: str | Path,
    params: np.ndarray,
    arm: str,
    *,
    db: str | Path | None = None,
    encoder_serials: tuple[int | None, ...] | None = None,
    operator: str | None = None,
    simulated: bool = False,
    interval_days: int | None = None,
) -> int:
    """Record the reverification (kind ``reverification``), linked to the calibration that
    wrote ``parameter_file`` (found by its hash); ``interval_days``: when the next one is due.

    The record's ``objective_mm`` is the worst P_Form (mm): the spread of the arm's points
    about one place, as F is for a calibration."""
    sha = hashlib.sha256(Path(parameter_file).read_bytes()).hexdigest()
    readings = np.array([p.readings_deg for p in done.points])
    now = utc_now()
    figures: dict = {f"{f.key}_um": f.value_um for f in done.figures}
    figures |= {
        "passed": done.passed,
        "failed": list(done.failed),
        "rule": done.specification.rule,
        "iso10360": [f.to_dict() for f in done.figures],
    }
    if interval_days is not None:
        figures["due_utc"] = due_after(now, interval_days)
    form_mm = max(s.form_mm for s in done.size_form)
    record = Record(
        kind="reverification",
        arm=arm,
        parameters=np.asarray(params, dtype=float),
        std={},
        held=[],
        objective_mm=float(form_mm),
        data_sha256=hashlib.sha256(readings.tobytes()).hexdigest(),
        verdict=done.lines()[-1],
        software_version=__version__,
        encoder_serials=encoder_serials,
        operator=operator,
        figures=figures,
        files={
            "parameter_file": str(Path(parameter_file).absolute()),
            "report": None if done.report_file is None else str(done.report_file.absolute()),
        },
        recorded_utc=now,
        parameter_file_sha256=sha,
        passed=done.passed,
        simulated=simulated,
    )
    with Records(db) as records:
        calibration = records.calibration_of(sha)
        if calibration is not None:  # the same arm: its serials, when these were not read
            serials = encoder_serials or calibration.encoder_serials
            record = dataclasses.replace(
                record, verified_record=calibration.id, encoder_serials=serials
            )
        return records.add(record)


def due_after(utc: str, days: int) -> str:
    """:func:`armcal.base.clock.due_after`, a bad interval a :class:`ConfigError`."""
    try:
        return clock.due_after(utc, days)
    except ValueError as err:
        raise ConfigError(str(err)) from err


def artefact_warnings(spec: Specification, today: str | None) -> tuple[str, ...]:
    """An artefact whose calibration is more than a year before ``today`` (ISO dates)."""
    if today is None:
        return ()
    out = []
    for what, identity, date in (
        ("reference sphere", spec.sphere.identity, spec.sphere.calibrated),
        ("length standard", spec.standard.identity, spec.standard.calibrated),
    ):
        if date and np.datetime64(date) + np.timedelta64(365, "D") < np.datetime64(today):
            out.append(f"the {what} {identity} was calibrated on {date}, over a year ago")
    return tuple(out)
