"""Writes a report folder: the PNGs, report.json, report.pdf and report.html, each atomically.

Each report is a folder of its own, never written over by a later run: next to the parameter
file ``params.toml``, the reports are ``params.reports/<UTC time>-<kind>/`` and
``params.report`` (``params.verify-report`` for a verification) is a symbolic link to the
latest, replaced atomically. A folder named with ``--report`` must not hold a report yet.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import MutableMapping
from pathlib import Path
from typing import Any

from armcal.base.atomicfile import atomic_write_bytes
from armcal.base.errors import OutputError
from armcal.base.jsonvalues import finite
from armcal.report.html import render
from armcal.report.pdf import pdf_bytes
from armcal.report.plots import draw_all

LINK_SUFFIX = {"calibration": ".report", "verification": ".verify-report"}


def default_link(parameter_file: str | Path, kind: str) -> Path:
    """``params.toml`` -> ``params.report`` (a verification: ``params.verify-report``)."""
    return Path(parameter_file).absolute().with_suffix(LINK_SUFFIX[kind])


def reports_folder(parameter_file: str | Path) -> Path:
    """``params.toml`` -> ``params.reports/``: every report of that parameter file."""
    return Path(parameter_file).absolute().with_suffix(".reports")


def check_folder(folder: str | Path, *, fresh: bool = True) -> None:
    """Refuse, before anything is written, a report folder that cannot be made or written:
    a file of that name, a nearest existing folder that is not writable, or (``fresh``) a
    folder that already holds a report.

    :raises OutputError: naming the folder.
    """
    folder = Path(folder).absolute()
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"report folder {folder}: a file of that name is in the way")
    if fresh and (folder / "report.json").exists():
        raise OutputError(
            f"report folder {folder} already holds a report, which is never written over: "
            "name another --report, or leave it out (a folder of its own per report)"
        )
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"report folder {folder}: {existing} is not a writable folder")


def check_link(link: Path) -> None:
    """Refuse a default report link whose name is taken by a file, or that cannot be made.

    :raises OutputError: naming it.
    """
    if link.exists() and not link.is_symlink() and not link.is_dir():
        raise OutputError(f"report link {link}: a file of that name is in the way")
    check_folder(reports_folder(link), fresh=False)


def new_folder(parent: Path, name: str) -> Path:
    """Make ``parent/name`` (``name-2``, ... if taken, by another process too): a folder no
    other report has.

    :raises OutputError: it cannot be made.
    """
    for n in range(1, 1000):
        folder = parent / (name if n == 1 else f"{name}-{n}")
        try:
            folder.mkdir(parents=True)
        except FileExistsError:
            continue
        except OSError as err:
            raise OutputError(f"report folder {folder}: cannot be made: {err}") from err
        return folder
    raise OutputError(f"report folder {parent / name}: 999 of that name exist already")


def point_link(link: Path, folder: Path) -> None:
    """Make ``link`` a symbolic link to ``folder`` (relative), replacing the old one atomically.

    A real folder of that name (a report of armcal 0.1) is moved into the reports folder first,
    as ``<its time>-earlier``: kept, not deleted.

    :raises OutputError: the link cannot be made.
    """
    try:
        if link.is_dir() and not link.is_symlink():
            when = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(link.stat().st_mtime))
            os.rename(link, new_folder(folder.parent, f"{when}-earlier"))
        temporary = link.with_name(f".{link.name}.{os.getpid()}.tmp")
        temporary.unlink(missing_ok=True)
        os.symlink(os.path.relpath(folder, link.parent), temporary)
        os.replace(temporary, link)
    except OSError as err:
        raise OutputError(f"report link {link}: cannot be made: {err}") from err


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
    Everything is made before the first file is written: a PDF that cannot be made leaves
    the folder empty, not half written.

    :raises OutputError: the folder cannot be made or a file in it cannot be written.
    """
    folder = _make_folder(folder)
    plots = draw_all(doc)
    doc["plots"] = [{"file": p.name, "title": p.title, "points": p.points} for p in plots]
    files = [(p.name, p.png) for p in plots]
    files.append(
        ("report.json", (json.dumps(finite(doc), indent=1, allow_nan=False) + "\n").encode())
    )
    page = render(doc, plots)
    files.append(("report.pdf", pdf_bytes(page)))
    files.append(("report.html", page.encode()))
    for name, data in files:
        try:
            atomic_write_bytes(folder / name, data, backup=False)
        except OSError as err:
            raise OutputError(f"report {folder / name}: cannot be written: {err}") from err
    return [folder / name for name, _ in files]
