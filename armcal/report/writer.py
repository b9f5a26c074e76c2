"""Writes a report folder: the PNGs, report.json and report.html, each atomically."""

from __future__ import annotations

import json
from collections.abc import MutableMapping
from pathlib import Path
from typing import Any

from armcal.jsonvalues import finite
from armcal.report.html import render
from armcal.report.plots import draw_all
from calib.atomicfile import atomic_write_bytes


def default_folder(parameter_file: str | Path) -> Path:
    """``params.toml`` -> ``params.report/``, next to it."""
    return Path(parameter_file).with_suffix(".report")


def write_report(folder: str | Path, doc: MutableMapping[str, Any]) -> list[Path]:
    """Draw the plots ``doc`` has data for, list them in ``doc["plots"]``, write everything.

    Returns the files written, report.html last (a reader that finds it finds the rest).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    plots = draw_all(doc)
    doc["plots"] = [{"file": p.name, "title": p.title, "points": p.points} for p in plots]
    written = []
    for plot in plots:
        written.append(folder / plot.name)
        atomic_write_bytes(written[-1], plot.png, backup=False)
    for name, text in (
        ("report.json", json.dumps(finite(doc), indent=1, allow_nan=False) + "\n"),
        ("report.html", render(doc, plots)),
    ):
        written.append(folder / name)
        atomic_write_bytes(written[-1], text.encode(), backup=False)
    return written
