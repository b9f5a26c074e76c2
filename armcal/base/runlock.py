"""One run per file: an advisory lock on ``<file>.lock``, held while a command runs.

Two ``calibrate`` runs on one journal used to interleave their saves (poses lost, parameters
from a mix of two sessions). The lock is ``fcntl.flock`` on a sidecar file holding who has it
(pid, host, start time, command line), for the refusal message only: the kernel releases a
flock when its process dies, so a killed run never blocks the next one, whatever the sidecar
says. The holder removes the sidecar when it ends; an acquirer checks after locking that the
name still points at the file it locked (else a releaser removed it meanwhile) and retries.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import stat
import sys
from pathlib import Path

from armcal.base.clock import utc_now
from armcal.base.errors import OutputError


def lock_path(target: Path) -> Path:
    return target.with_name(target.name + ".lock")


class RunLock:
    """The lock on one output file (a resolved path); :meth:`release` is safe to call twice."""

    def __init__(self, target: Path, fd: int) -> None:
        self.path = lock_path(target)
        self._fd: int | None = fd
        #: The lock's folder, held open: a folder renamed mid-run still loses its lock file.
        self._folder: int | None = None
        with contextlib.suppress(OSError):
            self._folder = os.open(self.path.parent, os.O_RDONLY | os.O_DIRECTORY)

    @classmethod
    def acquire(cls, target: Path, shown_as: str) -> RunLock:
        """Lock ``target`` for this process, or refuse at once naming the holder.

        :raises OutputError: another process holds it, or the sidecar cannot be created.
        """
        path = lock_path(target)
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
            except OSError as err:
                raise OutputError(f"cannot lock {shown_as} ({path}): {err.strerror}") from err
            try:
                st = os.fstat(fd)
                if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
                    raise OutputError(f"{path} is not armcal's lock file; remove it")
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise OutputError(
                        f"{shown_as} is in use by another armcal run ({_holder(fd)}); "
                        "wait for it to end or stop it"
                    ) from None
                if not _is_ours(fd):  # a Gemfile.lock beside --out Gemfile: not ours to delete
                    raise OutputError(
                        f"{path} is not armcal's lock file, and armcal would lock {shown_as} "
                        "with that name: rename that file, or write to another one"
                    )
                with contextlib.suppress(FileNotFoundError):
                    if os.stat(path).st_ino == st.st_ino:
                        with contextlib.suppress(OSError):  # a full disk: the lock still holds
                            _write_holder(fd)
                        return cls(target, fd)
            except BaseException:
                os.close(fd)
                raise
            os.close(fd)  # removed by its last holder between our open and our lock: again

    def release(self) -> None:
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            if self._folder is None:
                os.unlink(self.path)
            else:
                os.unlink(self.path.name, dir_fd=self._folder)
        os.close(self._fd)
        self._fd = None
        if self._folder is not None:
            os.close(self._folder)
            self._folder = None


#: What a lock file holds, one JSON object: who has the lock, for the refusal message.
HOLDER_KEYS = frozenset({"pid", "host", "started_utc", "command"})


def _is_ours(fd: int) -> bool:
    """Empty (just made, or its run was killed before writing) or a holder record of armcal's."""
    data = os.pread(fd, 4097, 0)
    if not data:
        return True
    try:
        holder = json.loads(data)
    except ValueError:
        return False
    return isinstance(holder, dict) and set(holder) == HOLDER_KEYS


def _write_holder(fd: int) -> None:
    holder = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "started_utc": utc_now(),
        "command": " ".join(["armcal", *sys.argv[1:]]),
    }
    os.ftruncate(fd, 0)
    os.pwrite(fd, (json.dumps(holder) + "\n").encode(), 0)


def _holder(fd: int) -> str:
    try:
        holder = json.loads(os.pread(fd, 4096, 0))
        return (
            f"process {int(holder['pid'])} on {holder['host']}, started {holder['started_utc']}: "
            f"{holder['command']}"
        )
    except (OSError, ValueError, KeyError, TypeError):
        return "a process that has not yet said which"
