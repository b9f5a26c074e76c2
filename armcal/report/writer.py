"""Writes a report folder: the PNGs, report.json, report.pdf and report.html, each atomically.

Each report is a folder of its own, never written over by a later run: next to the parameter
file ``params.toml``, the reports are ``params.reports/<UTC time>-<kind>/`` and
``params.report`` (``params.verify-report`` for a verification) is a symbolic link to the
latest, replaced atomically. A folder named with ``--report`` must not hold a report yet.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import MutableMapping
from pathlib import Path
from typing import Any

from armcal.base.atomicfile import atomic_write_all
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
    _check_limits(folder)
    if folder.is_symlink() and not folder.exists():
        raise OutputError(f"report folder {folder}: a symlink to nothing, or a loop")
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


#: Bytes a report's own files may add to its folder's path: a folder of its own in
#: ``params.reports/`` (``20261217T112813Z-verification-999``) and a file's temporary
#: (``.e_per_pose_B.png.<pid>.<random>.tmp``).
_INSIDE_BYTES = 96


def _check_limits(folder: Path) -> None:
    """A name over NAME_MAX or a path over PATH_MAX (``OSError: [Errno 36]`` at the first
    ``exists``, or at the write after the work) is refused by name, shortened in the message."""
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


def missing_folders(folder: Path) -> list[Path]:
    """``folder`` and those of its parents that do not exist yet, outermost first: what a job
    makes for its report, and removes again (:func:`remove_folders`) when it fails before its
    commit."""
    missing = [p for p in (folder, *folder.parents) if not p.exists() and not p.is_symlink()]
    return missing[::-1]


def make_folder(folder: Path) -> None:
    """Make the report folder (and its parents).

    :raises OutputError: it cannot be made (a file of that name, no permission, a full disk).
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"report folder {folder}: cannot be made: {err}") from err


def remove_folders(folders: list[Path]) -> None:
    """Remove what :func:`missing_folders` listed, innermost first, each only if still empty."""
    for folder in reversed(folders):
        with contextlib.suppress(OSError):
            folder.rmdir()


def render_report(doc: MutableMapping[str, Any]) -> list[tuple[str, bytes]]:
    """The report's files (name, content) in memory, report.html last: the plots ``doc`` has
    data for (listed in ``doc["plots"]``), report.json, report.pdf, report.html. A job renders
    them before it commits any output (``docs/robustness.md``)."""
    plots = draw_all(doc)
    doc["plots"] = [{"file": p.name, "title": p.title, "points": p.points} for p in plots]
    files = [(p.name, p.png) for p in plots]
    files.append(
        ("report.json", (json.dumps(finite(doc), indent=1, allow_nan=False) + "\n").encode())
    )
    page = render(doc, plots)
    files.append(("report.pdf", pdf_bytes(page)))
    files.append(("report.html", page.encode()))
    return files


def write_report(folder: str | Path, doc: MutableMapping[str, Any]) -> list[Path]:
    """Render the report (:func:`render_report`) and write its files into ``folder`` (made if
    needed), all or none; returns them, report.html last.

    :raises OutputError: the folder cannot be made or a file in it cannot be written.
    """
    folder = Path(folder)
    files = render_report(doc)
    make_folder(folder)
    atomic_write_all([(folder / name, data, False) for name, data in files])
    return [folder / name for name, _ in files]
