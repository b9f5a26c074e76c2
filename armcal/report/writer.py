"""Writes a report folder: the PNGs, report.json and report.html, each atomically."""

from __future__ import annotations

import json
import os
from collections.abc import MutableMapping
from pathlib import Path
from typing import Any

from armcal.base.atomicfile import atomic_write_bytes
from armcal.base.errors import OutputError
from armcal.base.jsonvalues import finite
from armcal.report.html import render
from armcal.report.plots import draw_all


def default_folder(parameter_file: str | Path) -> Path:
    """``params.toml`` -> ``params.report/``, next to it."""
    return Path(parameter_file).with_suffix(".report")


def check_folder(folder: str | Path) -> None:
    """Refuse, before anything is written, a report folder that cannot be made or written:
    a file of that name, or a nearest existing folder that is not writable.

    :raises OutputError: naming the folder.
    """
    folder = Path(folder).absolute()
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"report folder {folder}: a file of that name is in the way")
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"report folder {folder}: {existing} is not a writable folder")


def _make_folder(folder: str | Path) -> Path:
    """Create the report folder (and its parents) if needed.

    :raises OutputError: it cannot be made (a file of that name, no permission).
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"report folder {folder}: cannot be made: {err}") from err
    return folder


def write_report(folder: str | Path, doc: MutableMapping[str, Any]) -> list[Path]:
    """Draw the plots ``doc`` has data for, list them in ``doc["plots"]``, write everything.

    Returns the files written, report.html last (a reader that finds it finds the rest).

    :raises OutputError: the folder cannot be made or a file in it cannot be written.
    """
    folder = _make_folder(folder)
    plots = draw_all(doc)
    doc["plots"] = [{"file": p.name, "title": p.title, "points": p.points} for p in plots]
    files = [(p.name, p.png) for p in plots]
    files.append(
        ("report.json", (json.dumps(finite(doc), indent=1, allow_nan=False) + "\n").encode())
    )
    files.append(("report.html", render(doc, plots).encode()))
    for name, data in files:
        try:
            atomic_write_bytes(folder / name, data, backup=False)
        except OSError as err:
            raise OutputError(f"report {folder / name}: cannot be written: {err}") from err
    return [folder / name for name, _ in files]
