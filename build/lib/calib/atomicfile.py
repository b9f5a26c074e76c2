"""Crash-safe file replacement: a reader sees the old file or the new one, never a torn one."""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path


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
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=folder)
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return Path(tmp)


def atomic_write_bytes(path: str | Path, data: bytes, *, backup: bool = True) -> Path | None:
    """Replace ``path`` with ``data``: temporary file in the same folder, fsync, rename.

    With ``backup`` the previous file is first copied (by the same temporary-and-rename route) to
    ``<path>.bak``. Returns the backup's path, or None when there was no previous file.
    A failure at any step leaves ``path`` holding either its old or its new content.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    backup_path = None
    mode = stat.S_IMODE(path.stat().st_mode) if path.exists() else _default_mode()
    new = _write_temp(folder, path.name, data, mode)
    try:
        if backup and path.exists():
            backup_path = path.with_name(path.name + ".bak")
            old = _write_temp(folder, backup_path.name, path.read_bytes(), mode)
            try:
                os.replace(old, backup_path)
            except BaseException:
                with contextlib.suppress(OSError):
                    os.unlink(old)
                raise
        os.replace(new, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(new)
        raise
    _fsync_dir(folder)
    return backup_path
