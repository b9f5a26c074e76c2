"""Crash-safe file replacement, and the rules every output path obeys (``docs/formats.md``).

A reader sees the old file or the new one, never a torn one: the new content goes to a
temporary file in the same folder, is fsynced and renamed over the target. The rules:

- an output is a regular file or does not exist yet; a folder, device, FIFO or socket is
  refused before anything is opened (opening a FIFO hangs, reading ``/dev/zero`` never ends);
- a symlink is written through: its resolved target is replaced and the link kept;
- a file with more than one hard link is refused (renaming a new file over one name would leave
  the other names holding the old content, silently);
- backups are bounded: the previous file becomes ``<name>.bak``, the one before ``<name>.bak.2``
  and so on up to :data:`BACKUP_GENERATIONS`;
- temporary files are named ``.<name>.<pid>.<random>.tmp``; those of a writer that is no longer
  running (a killed run) are removed on the next write of the same file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from armcal.base.errors import OutputError
from armcal.base.inputfiles import file_kind

#: ``<name>.bak`` plus ``<name>.bak.2`` .. ``<name>.bak.N``: the previous N versions.
BACKUP_GENERATIONS = 3

#: Bytes the longest file made beside an output adds to its name: ``.<name>.bak.<pid>.<8>.tmp``
#: (a pid of up to 7 digits, mkstemp's 8 random characters).
_SIDECAR_CHARS = len("..bak...tmp") + 7 + 8


def check_output(path: str | Path) -> Path:
    """The file a write to ``path`` replaces (a symlink resolved), checked against the rules.

    Nothing is opened: only ``stat`` is called on the path and its folder.

    :raises OutputError: naming the path and what is wrong with it.
    """
    if str(path).endswith(("/", os.sep)):  # realpath would drop the slash and write a file
        raise OutputError(f"{path} ends with {os.sep}: it names a folder; an output is a file")
    target = Path(os.path.realpath(path))
    try:
        st = os.stat(target)
    except (FileNotFoundError, NotADirectoryError):
        st = None
    except OSError as err:
        raise OutputError(f"{path}: cannot use as an output: {err.strerror}") from err
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OutputError(
            f"{path} is {file_kind(st.st_mode)}; an output must be a regular file or not exist"
        )
    if st is not None and st.st_nlink > 1:
        raise OutputError(
            f"{path} has {st.st_nlink} hard links; replacing it would leave the other names "
            "with the old content: remove the other links or write to another file"
        )
    folder = target.parent
    if not folder.is_dir():
        what = "does not exist" if not folder.exists() else "is not a folder"
        raise OutputError(f"{path}: the folder {folder} {what}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: the folder {folder} is not writable")
    _check_name_length(path, target)
    return target


def _check_name_length(path: str | Path, target: Path) -> None:
    """Refuse a name too long for its temporary file, which would fail only after the work."""
    try:
        name_max = os.pathconf(target.parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        return
    longest = len(os.fsencode(target.name)) + _SIDECAR_CHARS
    if longest > name_max:
        raise OutputError(
            f"{path}: the name is too long: its temporary file would need {longest} bytes, "
            f"more than the {name_max} this folder allows; use a shorter name"
        )


def clean_stale_temporaries(target: Path) -> list[Path]:
    """Remove ``.<name>[.bak].<pid>.*.tmp`` files next to ``target`` whose writer has ended."""
    pattern = re.compile(rf"\.{re.escape(target.name)}(?:\.bak)?\.(\d+)\.\w+\.tmp")
    removed = []
    with contextlib.suppress(OSError):
        for entry in os.scandir(target.parent):
            match = pattern.fullmatch(entry.name)
            if match and not _running(int(match.group(1))) and entry.is_file(follow_symlinks=False):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return pid != 0
    return True


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _default_mode() -> int:
    """What ``open()`` would give a new file: 0o666 less the umask (mkstemp gives 0o600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _write_temp(folder: Path, name: str, data: bytes, mode: int) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.{os.getpid()}.", suffix=".tmp", dir=folder)
    try:
        os.fchmod(fd, mode)
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
    except BaseException:
        _discard(Path(tmp))
        raise
    finally:
        os.close(fd)
    return Path(tmp)


def _read_regular(path: Path) -> bytes:
    """The bytes of ``path``, refusing (without blocking) anything that is not a regular file."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    with os.fdopen(fd, "rb") as f:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise OutputError(f"{path} changed into {file_kind(mode)} while armcal ran")
        return f.read()


def _discard(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def backup_paths(target: Path) -> list[Path]:
    """``<name>.bak``, ``<name>.bak.2``, ..: newest first."""
    first = target.with_name(target.name + ".bak")
    return [first] + [
        target.with_name(f"{first.name}.{n}") for n in range(2, BACKUP_GENERATIONS + 1)
    ]


def _shift_backups(target: Path, old: Path) -> Path:
    """``old`` (a copy of ``target``'s content) becomes ``<name>.bak``, the older ones shift."""
    backups = backup_paths(target)
    try:
        for newer, older in zip(backups[-2::-1], backups[:0:-1], strict=True):
            if newer.is_file():
                os.replace(newer, older)
        os.replace(old, backups[0])
    except OSError as err:  # a folder named p.toml.bak: say so, not "cannot write p.toml"
        raise OutputError(
            f"cannot keep the previous {target.name} as {backups[0].name} (or shift the older "
            f"backups) in {target.parent}: {err.strerror or err}"
        ) from err
    return backups[0]


@dataclass
class _Staged:
    """One file of :func:`atomic_write_all`: its new content (and its backup copy) on disk."""

    path: str | Path
    target: Path
    new: Path | None = None
    old: Path | None = None

    def discard(self) -> None:
        for tmp in (self.new, self.old):
            if tmp is not None:
                _discard(tmp)

    def commit(self) -> Path | None:
        assert self.new is not None
        backup = _shift_backups(self.target, self.old) if self.old is not None else None
        self.old = None
        os.replace(self.new, self.target)
        self.new = None
        _fsync_dir(self.target.parent)
        return backup


def _stage(path: str | Path, data: bytes, backup: bool, staged: list[_Staged]) -> None:
    target = check_output(path)
    clean_stale_temporaries(target)
    entry = _Staged(path, target)
    staged.append(entry)
    exists = target.exists()
    mode = stat.S_IMODE(target.stat().st_mode) if exists else _default_mode()
    entry.new = _write_temp(target.parent, target.name, data, mode)
    if backup and exists:
        name = backup_paths(target)[0].name
        entry.old = _write_temp(target.parent, name, _read_regular(target), mode)


def atomic_write_all(writes: Sequence[tuple[str | Path, bytes, bool]]) -> list[Path | None]:
    """Replace several files together: ``(path, data, backup)`` each, as
    :func:`atomic_write_bytes` does one. Every new content and backup copy is written and
    fsynced before the first rename, so a failure while writing (a full disk) leaves every
    old file; the renames follow in the order given (a reader finding the last finds the rest).

    :raises OutputError: as :func:`atomic_write_bytes`, naming the file that failed.
    """
    staged: list[_Staged] = []
    current: str | Path = ""
    try:
        for current, data, backup in writes:
            _stage(current, data, backup, staged)
        backups = []
        for entry in staged:
            current = entry.path
            backups.append(entry.commit())
        return backups
    except OutputError:
        raise
    except OSError as err:
        reason = "the disk is full" if err.errno == errno.ENOSPC else err.strerror or str(err)
        raise OutputError(f"cannot write {current}: {reason}") from err
    finally:
        for entry in staged:
            entry.discard()


def atomic_write_bytes(path: str | Path, data: bytes, *, backup: bool = True) -> Path | None:
    """Replace ``path`` (through a symlink) with ``data``: temporary file, fsync, rename.

    With ``backup`` the previous file is kept as ``<path>.bak`` (older ones shift to
    ``.bak.2`` ..). Returns the backup's path, or None when there was no previous file. A failure
    at any step leaves ``path`` holding either its old or its new content.

    :raises OutputError: the path breaks a rule of the module docstring, or the write failed
        (missing or read-only folder, full disk); the message names the path and the reason.
    """
    return atomic_write_all([(path, data, backup)])[0]
