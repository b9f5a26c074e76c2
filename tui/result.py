"""The result card: what a technician reads first after an identification, then the detail.

Pure functions from a :class:`armcal.calib.identify.Identification` to text (no Textual): the
card's lines, a before/after table in um, the parameter changes with units, the file written and
what to run next, and the pictures (each pose's tip deviation from its seat's mean). The verdict
is the API's (:func:`armcal.api.judge`).
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass

import numpy as np

from armcal.api import Finished, Verdict
from armcal.calib.identify import Evaluation, Identification
from armcal.calib.objective import deviations
from armcal.calib.parameters import IS_ANGLE, NAMES
from armcal.calib.posedata import PoseData
from armcal.tui.plots import block_histogram, braille_scatter, framed, nice_ceiling, side_by_side
from armcal.tui.session import Session
from armcal.tui.units import scale, um, wrap


def verdict_head(verdict: Verdict) -> str:
    """The card's first line: a pass, or what failed and that it must not be loaded."""
    if verdict.passed:
        return "PASS against the tolerances:"
    failed = ", ".join(f.name for f in verdict.figures if not f.passed)
    return f"FAIL - {failed} over tolerance: do not load it into the controller"


def written_text(finished: Finished) -> str:
    """The banner's word once written: the file written, or the one kept."""
    if finished.parameter_file is None:
        return f"kept {finished.kept.name if finished.kept else 'the file'}; attempt recorded"
    backup = finished.parameter_backup
    kept = f" (previous kept as {backup.name})" if backup is not None else ""
    if finished.kept is not None:
        kept = f" ({finished.kept.name} kept as it was)"
    failed = finished.verdict is not None and not finished.verdict.passed
    return f"wrote {finished.parameter_file.name}{kept}" + (
        ": FAILED, do not load it into the controller" if failed else ""
    )


def where_it_went(finished: Finished, next_command: str) -> list[str]:
    """The result card's first lines once written: the parameter file and its backup, or the
    one kept, the report folder, the record, and what to run next."""
    lines = []
    if finished.parameter_file is not None:
        lines.append(f"parameter file {finished.parameter_file}")
    if finished.parameter_backup is not None:
        lines.append(f"  previous kept as {finished.parameter_backup}")
    if finished.kept is not None:
        lines.append(f"kept {finished.kept} as it was")
    if finished.report_files:
        lines.append(f"report folder {finished.report_files[-1].parent}")
        lines.append("  report.pdf (also report.html, report.json)")
    if finished.record_id is not None:
        written = "" if finished.parameter_file is not None else ", parameter file not written"
        lines.append(f"recorded as {finished.kind} {finished.record_id}{written}")
    if finished.change is not None:
        lines.append(finished.change.message())
    return [*lines, f"next: {next_command}"]


def next_command(finished: Finished, session: Session) -> str:
    """What to run next: a failed result is calibrated again; a passing one verified at
    seats the fit did not use, with the same encoders and records database (recorded
    linked to this calibration) and the verification's seats and bars, in full."""
    if finished.verdict is not None and not finished.verdict.passed:
        return "capture more poses, more seats or a bar (c), and calibrate again"
    params = finished.parameter_file or finished.kept or session.out_path
    command = shlex.join(["armcal", "verify", *session.verify_argv, "--params", str(params)])
    if finished.parameter_file is None:  # kept the old file: the card verifies no file
        return command
    return f"press v to verify here ({session.verification.text()})\n  or run: {command}"


def card_lines(
    result: Identification, verdict: Verdict, nominal: np.ndarray, width: int
) -> list[str]:
    """The card below what was written: the verdict and its figures, before/after, the
    accuracy and the screening, the parameter changes; paragraphs wrapped whole to ``width``
    (a figure kept with its unit)."""
    total = len(result.screening.kept) + len(result.screening.excluded)
    return [
        *wrap(verdict_head(verdict), width),
        *(f"  {'ok' if f.passed else 'FAILED'} {f.text()}" for f in verdict.figures),
        "",
        *comparison_table(result),
        "",
        *wrap(result.accuracy.headline(), width),
        f"outlier screening: {len(result.screening.excluded)} of {total} poses excluded",
        *result.screening.notes()[1:],
        "",
        "parameter changes (identified - nominal, ±1 sigma):",
        *parameter_changes(result, nominal, width),
    ]


def _rows(ev: Evaluation) -> dict[str, float]:
    rows = {
        "F": ev.objective_mm,
        "2 sigma": max(s.spat_2sigma_mm for s in ev.seats),
        "max E": max(s.spat_max_mm for s in ev.seats),
    }
    rows |= {f"bar {name} error": err for name, err in ev.length_errors_mm.items()}
    return {k: 1000.0 * v for k, v in rows.items()}


def comparison_table(result: Identification) -> list[str]:
    """Before/after in um on the training and (when any) held-out poses; worst seat for the
    per-seat figures."""
    parts = [p for p in ("train", "holdout") if p in result.after]
    names = {"train": "training", "holdout": "held-out"}
    head = "".join(f"{names[p] + ' poses':>20}" for p in parts)
    lines = [
        f"{'um':<15}{head}",
        f"{'(worst seat)':<15}" + f"{'before':>10}{'after':>10}" * len(parts),
    ]
    before = {p: _rows(result.before[p]) for p in parts}
    after = {p: _rows(result.after[p]) for p in parts}
    for key in before[parts[0]]:
        cells = "".join(f"{um(before[p][key]):>10}{um(after[p][key]):>10}" for p in parts)
        lines.append(f"{key:<15}{cells}")
    return lines


def two_figures(value: float) -> str:
    """``value`` with two significant figures, never in exponent form (0.41, 12, 1300)."""
    if value == 0 or not np.isfinite(value):
        return f"{value:.0f}" if np.isfinite(value) else str(value)
    decimals = max(0, 1 - int(np.floor(np.log10(abs(value)))))
    return f"{round(value, decimals):.{decimals}f}"


def parameter_changes(result: Identification, nominal: np.ndarray, width: int = 80) -> list[str]:
    """Identified minus nominal of each free parameter in um or mdeg, with its 1-sigma to two
    significant figures (the change to the same digits), as many to a line as fit in
    ``width`` columns."""
    cells = []
    for name in result.free:
        i = NAMES.index(name)
        unit = "mdeg" if IS_ANGLE[i] else "um"
        change = 1000.0 * (result.parameters[i] - nominal[i])
        std = result.precision.std.get(name)
        if std is None:
            cells.append(f"{name} {change:+.1f} {unit}")
            continue
        spread = two_figures(1000.0 * std)
        decimals = len(spread.partition(".")[2])
        cells.append(f"{name} {change:+.{decimals}f} ±{spread} {unit}")
    cell = max((len(c) for c in cells), default=0) + 2
    per_line = max(1, width // cell)
    return [
        "".join(f"{c:<{cell}}" for c in cells[k : k + per_line]).rstrip()
        for k in range(0, len(cells), per_line)
    ]


def detail(result: Identification) -> list[str]:
    """Per seat, what was held, the precision and the notes."""
    lines = [
        f"{result.algorithm}: {result.train_poses} training poses, {result.holdout_poses} "
        f"held out, {result.time_s:.1f} s",
        f"{'per seat (um)':<14}{'poses':>6}{'F before':>10}{'F after':>9}"
        f"{'2 sigma before':>16}{'after':>7}",
    ]
    for part in result.after:
        for b, a in zip(result.before[part].seats, result.after[part].seats, strict=True):
            lines.append(
                f"{part + ' ' + a.seat:<14}{a.poses:>6}{um(1000 * b.objective_mm):>10}"
                f"{um(1000 * a.objective_mm):>9}{um(1000 * b.spat_2sigma_mm):>16}"
                f"{um(1000 * a.spat_2sigma_mm):>7}"
            )
    lines.append(f"held at nominal: {', '.join(result.held) or 'none'}")
    lines.append(
        f"condition number {result.precision.condition_number:.0f}; figures on the written "
        f"parameters, all poses: F {um(1000 * result.written['after'].objective_mm)} um"
    )
    if result.precision.correlated:
        pairs = ", ".join(f"{a}~{b} ({r:+.2f})" for a, b, r in result.precision.correlated[:6])
        lines.append(f"strongly correlated: {pairs}")
    lines += [f"note: {n}" for n in result.notes]
    return lines


@dataclass(frozen=True)
class TipDeviations:
    """Each pose's tip minus its seat's mean tip (um), with nominal and identified parameters."""

    seats: tuple[str, ...]
    seat_of_pose: np.ndarray
    before_um: np.ndarray
    after_um: np.ndarray

    @classmethod
    def of(cls, nominal: np.ndarray, parameters: np.ndarray, data: PoseData) -> TipDeviations:
        both = deviations(np.stack([nominal, parameters]), data) * 1000.0
        return cls(data.seat_names, data.seat_index, both[0], both[1])


def picture_lines(nominal: np.ndarray, parameters: np.ndarray, data: PoseData) -> list[str]:
    """The pictures beside or below the card: the histogram of E, then each seat's scatters."""
    dev = TipDeviations.of(nominal, parameters, data)
    return [*histogram_lines(dev), "", *scatter_lines(dev)]


def scatter_lines(dev: TipDeviations, width: int = 16, height: int = 4) -> list[str]:
    """Per seat: x-y and x-z of the tip deviations, before and after, each at its own scale."""
    lines = []
    for i, seat in enumerate(dev.seats):
        blocks = []
        for when, d in (("before", dev.before_um), ("after", dev.after_um)):
            d = d[dev.seat_of_pose == i]
            r = nice_ceiling(float(np.abs(d).max()) if len(d) else 0.0)
            for a, b in ((0, 1), (0, 2)):
                plot = braille_scatter(d[:, a], d[:, b], width, height, r)
                title = f"{when} x-{'xyz'[b]} ±{scale(r)}"
                blocks.append(framed(plot, title))
        lines.append(f"seat {seat}: each pose's tip minus the seat's mean tip")
        lines += side_by_side(blocks, gap=1)
    return lines


def histogram_lines(dev: TipDeviations, bins: int = 30, height: int = 4) -> list[str]:
    """Distribution of E = |tip - seat mean| (um), before and after, each from 0 to its top."""
    blocks = []
    for when, d in (("before", dev.before_um), ("after", dev.after_um)):
        e = np.linalg.norm(d, axis=1)
        top = nice_ceiling(float(e.max()) if len(e) else 0.0)
        bars = block_histogram(e, bins, height, top)
        axis = f"0{scale(top):>{bins - 1}}"
        blocks.append([f"E {when}, {len(e)} poses", *bars, axis])
    return side_by_side(blocks, gap=4)
