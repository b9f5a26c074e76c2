"""The report's PNG plots, drawn with matplotlib's Agg backend (no display needed).

Each function takes the report document (:mod:`armcal.report.content`), draws one figure and
returns a :class:`Plot`: the PNG bytes and how many data points it drew, counted from the
figure's own artists, so a test can check the plot shows every pose.

Drawn light, as most of a report's time was matplotlib's (``bench/report.py``): figures made
without pyplot, titles at a fixed height (no search for overlapping tick labels), at most five
ticks an axis (each tick is five artists), a histogram as one outline, and the PNGs written as
opaque RGB, which WeasyPrint embeds in report.pdf without splitting off and encoding an alpha
mask for each.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import Collection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator
from PIL import Image

from armcal.base.escaping import plot_text

DPI = 90
BEFORE, AFTER, HELD = "#c0504d", "#1f77b4", "#999999"


@dataclass(frozen=True)
class Plot:
    """One drawn figure: file name, title, PNG bytes, and the number of data points drawn."""

    name: str
    title: str
    png: bytes
    points: int


def _render(name: str, title: str, fig: Figure) -> Plot:
    points = 0
    for ax in fig.axes:
        for artist in ax.get_children():
            if isinstance(artist, Line2D) and artist.get_gid() == "data":
                points += np.size(artist.get_xdata())
            elif isinstance(artist, Collection) and artist.get_gid() == "data":
                points += len(np.asarray(artist.get_offsets()))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba())
    buffer = io.BytesIO()
    image.convert("RGB").save(buffer, format="PNG", dpi=(DPI, DPI))
    return Plot(name, title, buffer.getvalue(), points)


#: Most ticks an axis gets: fewer tick artists to make and draw.
_TICKS = 5


def _figure(rows: int, cols: int, size: tuple[float, float], **options: Any) -> tuple[Figure, Any]:
    """A figure of ``rows`` x ``cols`` axes (a 2-D array), each with at most :data:`_TICKS`
    ticks an axis."""
    fig = Figure(figsize=size, dpi=DPI)
    axes = fig.subplots(rows, cols, squeeze=False, **options)
    for ax in axes.flat:
        ax.xaxis.set_major_locator(MaxNLocator(_TICKS))
        ax.yaxis.set_major_locator(MaxNLocator(_TICKS))
    return fig, axes


def _title(ax: Axes, title: str) -> None:
    """A title at a fixed height: matplotlib's own placement measures every tick label."""
    ax.set_title(title, fontsize=9, y=1.0, pad=4)


def _layout(fig: Figure, **margins: float) -> None:
    """Fixed margins: ``tight_layout`` would draw every figure twice (a third of the time)."""
    fig.subplots_adjust(**{**_MARGINS, **margins})


_MARGINS = {"left": 0.09, "right": 0.98, "bottom": 0.12, "top": 0.92, "wspace": 0.25, "hspace": 0.5}


def _label(ax: Axes, title: str, xlabel: str, ylabel: str) -> None:
    _title(ax, plot_text(title))
    ax.set_xlabel(plot_text(xlabel), fontsize=8)
    ax.set_ylabel(plot_text(ylabel), fontsize=8)
    ax.tick_params(labelsize=7)


def _by_seat(doc: Mapping[str, Any]) -> list[tuple[str, np.ndarray]]:
    seats = np.array(doc["poses"]["seat"])
    return [(s["seat"], np.flatnonzero(seats == s["seat"])) for s in doc["seats"]]


def error_per_pose(doc: Mapping[str, Any]) -> Plot:
    """E of every pose before and after, one panel per seat (the paper's Figs 5 and 6)."""
    before = np.array(doc["poses"]["error_before_mm"])
    after = np.array(doc["poses"]["error_after_mm"])
    seats = _by_seat(doc)
    fig, axes = _figure(len(seats), 2, (9, 2.4 * len(seats)))
    for row, (seat, idx) in enumerate(seats):
        n = np.arange(1, len(idx) + 1)
        for ax, values, colour, when in (
            (axes[row, 0], before, BEFORE, "nominal"),
            (axes[row, 1], after, AFTER, "identified"),
        ):
            ax.plot(n, values[idx], "o-", ms=2.5, lw=0.6, color=colour, gid="data")
            _label(ax, f"seat {seat}: E, {when} parameters", "pose", "E (mm)")
            ax.xaxis.set_major_locator(MaxNLocator(_TICKS, integer=True))  # poses are counted
    _layout(fig, hspace=0.6)
    return _render("error_per_pose.png", "E per pose before and after", fig)


def error_distribution(doc: Mapping[str, Any]) -> Plot:
    """Histograms of E before and after, all seats (different scales: two panels)."""
    fig, axes = _figure(1, 2, (9, 2.8))
    for ax, key, colour, when in (
        (axes[0, 0], "error_before_mm", BEFORE, "nominal"),
        (axes[0, 1], "error_after_mm", AFTER, "identified"),
    ):
        values = np.array(doc["poses"][key])
        ax.stairs(*np.histogram(values, bins=20), fill=True, color=colour)
        ax.plot(values, np.zeros_like(values), "|", color="k", ms=6, gid="data")
        _label(ax, f"distribution of E, {when} parameters", "E (mm)", "poses")
    _layout(fig, bottom=0.16)
    return _render("error_distribution.png", "Distribution of E before and after", fig)


def axis_deviations(doc: Mapping[str, Any]) -> Plot:
    """x, y and z of ``p_k - mean(p)`` per pose, before and after (the paper's Tables 6-8)."""
    fig, axes = _figure(3, 2, (9, 6), sharex=True)
    for col, (key, colour, when) in enumerate(
        (("deviation_before_mm", BEFORE, "nominal"), ("deviation_after_mm", AFTER, "identified"))
    ):
        dev = np.array(doc["poses"][key]).reshape(-1, 3)
        n = np.arange(1, len(dev) + 1)
        for row, axis in enumerate("xyz"):
            ax = axes[row, col]
            ax.plot(n, dev[:, row], ".", ms=3, color=colour, gid="data")
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_ylabel(f"d{axis} (mm)", fontsize=8)
            ax.tick_params(labelsize=7)
        _title(axes[0, col], f"deviation from the seat mean, {when}")
        axes[2, col].set_xlabel("pose (all seats)", fontsize=8)
    _layout(fig, bottom=0.08, top=0.95, hspace=0.3)
    return _render("axis_deviations.png", "Per-axis deviations before and after", fig)


def parameter_changes(doc: Mapping[str, Any]) -> Plot:
    """Identified minus nominal with 2-sigma bars; held parameters drawn grey, marked 'held'."""
    rows = doc["parameters"]
    fig, axes = _figure(1, 2, (9, 5.5))
    for ax, unit in zip(axes.flat, ("mm", "deg"), strict=True):
        mine = [r for r in rows if r["unit"] == unit]
        y = np.arange(len(mine))[::-1]
        change = np.array([r["change"] for r in mine])
        sd = np.array([0.0 if r["std"] is None else r["std"] for r in mine])
        colours = [HELD if r["held"] else AFTER for r in mine]
        ax.barh(y, change, color=colours)
        bars = ax.errorbar(change, y, xerr=2 * sd, fmt="o", ms=2.5, color="k", lw=0.8)
        bars.lines[0].set_gid("data")
        for yi, r in zip(y, mine, strict=True):
            if r["held"]:
                ax.text(0, yi, " held", va="center", fontsize=7, color=HELD)
        ax.set_yticks(y, [r["name"] for r in mine], fontsize=7)
        ax.axvline(0.0, color="k", lw=0.5)
        ax.set_xlabel(f"identified - nominal ({unit}), bars 2 sigma", fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
    _layout(fig, bottom=0.1, top=0.97, wspace=0.3)
    return _render("parameter_changes.png", "Parameter changes with 2-sigma uncertainty", fig)


def predicted_accuracy(doc: Mapping[str, Any]) -> Plot:
    """The predicted point error bound at every test point of ``armcal.calib.volumetric`` (top
    view, coloured), and the point and bar bounds sorted against the headline figures."""
    accuracy = doc["accuracy"]
    points = np.asarray(accuracy["points_mm"], dtype=float).reshape(-1, 3)
    point_um = np.asarray(accuracy["point_bound_um"]["total"], dtype=float)
    fig, axes = _figure(1, 2, (9, 3.4))
    top, ranked = axes.flat
    shown = top.scatter(points[:, 0], points[:, 1], c=point_um, s=10, cmap="viridis", gid="data")
    fig.colorbar(shown, ax=top, label="upper bound (um)")
    top.set_aspect("equal", adjustable="datalim")
    _label(top, "predicted point error, top view", "x (mm)", "y (mm)")
    ranked.plot(np.sort(point_um), ".", ms=3, color=AFTER, label="points")
    if accuracy.get("length_bound_um") is not None:
        bars_um = np.sort(np.asarray(accuracy["length_bound_um"]["total"], dtype=float))
        ranked.plot(bars_um, ".", ms=3, color=BEFORE, label="bar lengths")
    for what, colour in (("point", "k"), ("length", BEFORE)):
        for which, style in (("median", "--"), ("worst", ":")):
            value = accuracy.get(f"{which}_{what}_um")
            if value is not None:  # lengths: None when the scale is held
                ranked.axhline(value, ls=style, color=colour, lw=0.8, label=f"{which} {what}")
    _label(ranked, "sorted", "test point or bar (sorted)", "predicted upper bound (um)")
    ranked.legend(fontsize=7)
    _layout(fig, bottom=0.16, wspace=0.35)
    return _render("predicted_accuracy.png", "Predicted accuracy over the workspace", fig)


def verification_results(doc: Mapping[str, Any]) -> Plot:
    """Each verification check's error against its limit."""
    checks = doc["verification"]["checks"]
    fig, axes = _figure(1, 1, (9, 0.5 + 0.3 * max(len(checks), 3)))
    ax = axes[0, 0]
    y = np.arange(len(checks))[::-1]
    errors = np.array([c["error_um"] for c in checks])
    limits = np.array([c["limit_um"] for c in checks])
    ax.barh(y, errors, color=[AFTER if c["passed"] else BEFORE for c in checks])
    ax.plot(limits, y, "|", ms=12, color="k", gid="data")
    ax.set_yticks(y, [plot_text(c["name"]) for c in checks], fontsize=7)
    ax.set_xlabel("error (um); | the limit", fontsize=8)
    _layout(fig, left=0.25, bottom=0.2)
    return _render("verification.png", "Verification", fig)


def draw_all(doc: Mapping[str, Any]) -> list[Plot]:
    """Every plot the document has data for, in the order the report shows them."""
    plots = []
    if doc.get("poses"):
        plots += [error_per_pose(doc), error_distribution(doc), axis_deviations(doc)]
    if doc.get("parameters"):
        plots.append(parameter_changes(doc))
    if (doc.get("accuracy") or {}).get("points_mm"):
        plots.append(predicted_accuracy(doc))
    if (doc.get("verification") or {}).get("checks"):
        plots.append(verification_results(doc))
    return plots
