"""The files a command writes, claimed before any work starts: checked, distinct, locked.

Every writing command declares its outputs and inputs (:class:`CommandFiles`, by option name);
:func:`claim` then refuses, before anything is read or captured, an output that breaks the rules
of :mod:`armcal.base.atomicfile` (not a regular file, several hard links, a missing or read-only
folder), two outputs naming one file, and an output that is also an input (the same resolved
path or the same inode: ``fk --poses q.csv --out q.csv``, ``--journal j.json --poses-out j.json``),
any file named like what armcal keeps beside an output or the records database (the lock, the
backups, the temporaries; SQLite's ``-wal``, ``-shm`` and ``-journal``): ``--out q.csv --truth
q.csv.lock`` lost the truth when the lock was removed; and locks every output for the run
(:mod:`armcal.base.runlock`). The records database is ``kept``: checked against the outputs,
never locked (concurrent runs record into one database).
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from armcal.base.atomicfile import backup_paths, check_output
from armcal.base.errors import OutputError
from armcal.base.runlock import RunLock, lock_path


@dataclass(frozen=True)
class CommandFiles:
    """``{"--out": path or None, ...}``: what a command will write, what it reads, and the
    file it keeps records in (``--db``, when a file)."""

    outputs: Mapping[str, str | None]
    inputs: Mapping[str, str | None] = field(default_factory=dict)
    kept: Mapping[str, str | None] = field(default_factory=dict)


#: What SQLite makes beside a database file.
_SQLITE_SIDECARS = ("-wal", "-shm", "-journal")


def reserved_names(target: Path, *, database: bool = False) -> dict[Path, str]:
    """The files armcal makes beside the output (or records database) ``target``, each with
    what it is: no other file a command names may be one of them."""
    if database:
        return {target.with_name(target.name + end): "SQLite's file" for end in _SQLITE_SIDECARS}
    names = {lock_path(target): "the run lock"}
    names.update((backup, "a backup") for backup in backup_paths(target))
    return names


def _temporary_of(path: Path, target: Path) -> bool:
    """``path`` is named like a temporary of ``target``'s writes (removed as stale)."""
    pattern = rf"\.{re.escape(target.name)}(?:\.bak)?\.\d+\.\w+\.tmp"
    return path.parent == target.parent and re.fullmatch(pattern, path.name) is not None


def _identity(path: str) -> tuple[str, tuple[int, int] | None]:
    real = os.path.realpath(path)
    try:
        st = os.stat(real)
    except OSError:
        return real, None
    return real, (st.st_dev, st.st_ino)


def check_files(files: CommandFiles) -> dict[str, Path]:
    """The resolved target of each given output, after every check but the lock.

    :raises OutputError: naming the option(s) and the file.
    """
    targets: dict[str, Path] = {}
    seen: dict[object, str] = {}
    for option, path in files.outputs.items():
        if not path:
            continue
        targets[option] = check_output(path)
        real, inode = _identity(path)
        for key in (real, inode):
            if key is not None and key in seen:
                raise OutputError(f"{option} and {seen[key]} name the same file {path}")
            if key is not None:
                seen[key] = option
    for group, what, mend in (
        (
            files.inputs,
            "the input",
            "writing it would destroy what is being read; write to another file",
        ),
        (files.kept, "the records database", "give them different names"),
    ):
        for option, path in group.items():
            clash = _output_named(seen, path)
            if clash:
                raise OutputError(
                    f"{clash} {files.outputs[clash]} is also {what} {option} {path}: {mend}"
                )
    _check_reserved(files, targets)
    return targets


def _output_named(seen: dict[object, str], path: str | None) -> str | None:
    """The output option already naming the file at ``path`` (by real path or inode), if any."""
    if not path:
        return None
    real, inode = _identity(path)
    return seen.get(real) or (seen.get(inode) if inode is not None else None)


def _check_reserved(files: CommandFiles, targets: Mapping[str, Path]) -> None:
    """No file the command names is one armcal makes beside an output or the database."""
    owners = [(option, Path(os.path.realpath(target)), False) for option, target in targets.items()]
    owners += [
        (option, Path(os.path.realpath(path)), True) for option, path in files.kept.items() if path
    ]
    named = {**files.inputs, **files.kept, **files.outputs}
    for option, path in named.items():
        if not path:
            continue
        real = Path(os.path.realpath(path))
        for owner, target, database in owners:
            what = reserved_names(target, database=database).get(real)
            if what is None and not database and _temporary_of(real, target):
                what = "a temporary file"
            if what is not None:
                raise OutputError(
                    f"{option} {path} is named like {what} armcal keeps beside {owner} "
                    f"{named[owner]}, which it would replace or remove: name another file"
                )


@contextlib.contextmanager
def claim(files: CommandFiles) -> Iterator[dict[str, Path]]:
    """Check ``files`` and hold a run lock on every output until the block ends.

    :raises OutputError: a check failed or another run holds one of the outputs.
    """
    targets = check_files(files)
    with contextlib.ExitStack() as stack:
        for option, target in sorted(targets.items(), key=lambda item: str(item[1])):
            lock = RunLock.acquire(target, f"{option} {files.outputs[option]}")
            stack.callback(lock.release)
        yield targets
