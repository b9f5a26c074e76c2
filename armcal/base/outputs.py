"""The files a command writes, claimed before any work starts: checked, distinct, locked.

Every writing command declares its outputs and inputs (:class:`CommandFiles`, by option name);
:func:`claim` then refuses, before anything is read or captured, an output that breaks the rules
of :mod:`armcal.base.atomicfile` (not a regular file, several hard links, a missing or read-only
folder), two outputs naming one file, and an output that is also an input (the same resolved
path or the same inode: ``fk --poses q.csv --out q.csv``, ``--journal j.json --poses-out j.json``),
and locks every output for the run (:mod:`armcal.base.runlock`).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from armcal.base.atomicfile import check_output
from armcal.base.errors import OutputError
from armcal.base.runlock import RunLock


@dataclass(frozen=True)
class CommandFiles:
    """``{"--out": path or None, ...}``: what a command will write and what it reads."""

    outputs: Mapping[str, str | None]
    inputs: Mapping[str, str | None] = field(default_factory=dict)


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
    for option, path in files.inputs.items():
        if not path:
            continue
        real, inode = _identity(path)
        clash = seen.get(real) or (seen.get(inode) if inode is not None else None)
        if clash:
            raise OutputError(
                f"{clash} {files.outputs[clash]} is also the input {option} {path}: "
                "writing it would destroy what is being read; write to another file"
            )
    return targets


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
