"""Reading the files armcal is given: regular files of sane size, UTF-8 text, TOML.

Every reader (profiles, parameter files, pose files, journals, encoder configurations, fault
schedules) goes through here, so a folder, FIFO or device named as an input, a huge file or
bytes that are not UTF-8 become one :class:`~armcal.base.errors.DataFileError` naming the file,
never a hang (a FIFO is not opened) or a traceback.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from armcal.base import inputlimits
from armcal.base.errors import DataFileError

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
)


def file_kind(mode: int) -> str:
    """``"a regular file"``, ``"a folder"``, ``"a FIFO"``, ... for an ``st_mode``."""
    return next((name for test, name in _KINDS if test(mode)), "a regular file")


def read_input_bytes(path: str | Path, kind: str) -> bytes:
    """The bytes of the regular file ``path``, a ``kind`` of :data:`inputlimits.MAX_BYTES`.

    :raises DataFileError: missing, not a regular file, or unreadable; the message names the
        file. :class:`~armcal.base.inputlimits.InputLimitError`: larger than its kind's limit.
    """
    limit = inputlimits.MAX_BYTES[kind]
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise DataFileError(path, f"is {file_kind(st.st_mode)}, not a file")
        if st.st_size > limit:
            raise _too_large(path, kind, st.st_size, limit)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as f:
            data = f.read(limit + 1)  # a file growing while read
        if len(data) > limit:
            raise _too_large(path, kind, len(data), limit)
        return data
    except FileNotFoundError:
        raise DataFileError(path, "no such file") from None
    except OSError as err:
        raise DataFileError(path, f"cannot read: {err.strerror or err}") from err


def _too_large(path: str | Path, kind: str, size: int, limit: int) -> DataFileError:
    return inputlimits.InputLimitError(
        path, f"{size} bytes: over armcal's input limit of {limit} bytes for a {kind}"
    )


def read_input_text(path: str | Path, kind: str) -> str:
    """The UTF-8 text of ``path`` (a leading byte-order mark dropped), lines ending in LF
    whether the file ends them in CRLF, LF or CR alone (old Mac editors: the CSV reader took
    such a file for one line and gave Python's "universal-newline mode" hint).

    :raises DataFileError: as :func:`read_input_bytes`, or the bytes are not UTF-8.
    """
    data = read_input_bytes(path, kind)
    try:
        return data.decode("utf-8-sig").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        raise DataFileError(path, f"not UTF-8 text (byte {err.start})", line=line) from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file within :mod:`armcal.base.inputlimits`; a syntax error becomes a
    DataFileError naming the file and line."""
    text = read_input_text(path, "TOML")
    inputlimits.check_toml(path, text)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise DataFileError(path, f"not valid TOML: {err}") from err
    except RecursionError:
        raise inputlimits.too_deep(path) from None


def printable_name(name: str) -> bool:
    """A name for a table or a header (an arm's, a seat's): not blank, and no control
    characters (a newline in an arm name broke the history table)."""
    return bool(name.strip()) and name.isprintable()
