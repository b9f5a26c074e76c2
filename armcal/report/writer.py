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
    _check_limits(folder)
    if folder.is_symlink() and not folder.exists():
        raise OutputError(f"report folder {folder}: a symlink to nothing, or a loop")
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"report folder {folder}: a file of that name is in the way")
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"report folder {folder}: {existing} is not a writable folder")


#: Bytes the report's own files add to the folder's path (``/e_per_pose_B.png.<tmp>``).
_INSIDE_BYTES = 64


def _check_limits(folder: Path) -> None:
    """A name over NAME_MAX or a path over PATH_MAX (``OSError: [Errno 36]`` at the first
    ``exists``) is refused by name, shortened in the message."""
    try:
        name_max = os.pathconf("/", "PC_NAME_MAX")
        path_max = os.pathconf("/", "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    shown = str(folder) if len(str(folder)) <= 80 else f"{str(folder)[:60]}..."
    too_long = next((part for part in folder.parts if len(os.fsencode(part)) > name_max), None)
    if too_long is not None:
        raise OutputError(
            f"report folder {shown}: the name {too_long[:40]}... is longer than the {name_max} "
            "bytes a file name may have; use a shorter name"
        )
    if len(os.fsencode(str(folder))) + _INSIDE_BYTES > path_max:
        raise OutputError(
            f"report folder {shown}: the path is longer than the {path_max} bytes the system "
            "allows (with the report's files); use a shorter path"
        )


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
    return write_files(folder, render_report(doc))


def render_report(doc: MutableMapping[str, Any]) -> list[tuple[str, bytes]]:
    """The report's files (name, content), plots drawn and listed in ``doc["plots"]``, in
    memory: a job renders them before it commits any output (``docs/robustness.md``)."""
    plots = draw_all(doc)
    doc["plots"] = [{"file": p.name, "title": p.title, "points": p.points} for p in plots]
    files = [(p.name, p.png) for p in plots]
    files.append(
        ("report.json", (json.dumps(finite(doc), indent=1, allow_nan=False) + "\n").encode())
    )
    files.append(("report.html", render(doc, plots).encode()))
    return files


def write_files(folder: str | Path, files: list[tuple[str, bytes]]) -> list[Path]:
    """Write :func:`render_report`'s files into ``folder`` (made if needed), report.html last.

    :raises OutputError: the folder cannot be made or a file in it cannot be written.
    """
    folder = _make_folder(folder)
    for name, data in files:
        try:
            atomic_write_bytes(folder / name, data, backup=False)
        except OSError as err:
            raise OutputError(f"report {folder / name}: cannot be written: {err}") from err
    return [folder / name for name, _ in files]
