"""The standard streams of the command line: any locale, full or closed, nothing raw.

Every character that is not printable is written as its escape
(:func:`armcal.base.escaping.terminal_text`: ESC as ``\\x1b``, a bidi override as ``\\u202e``),
whatever it came from (a path, a name read from a records database or an encoder, an option
echoed in an error): nothing armcal prints can move the cursor, retitle the terminal or reorder
a line. Newlines are kept; a name that must stay on its line is escaped where it is put there.

Under a locale that is not UTF-8 (``LC_ALL=en_US.ISO-8859-1``, ``C``) a seat or arm name outside
it is written with a backslash escape, never a ``UnicodeEncodeError`` after the work. A stdout
that cannot take more (full: ``> /dev/full``; an I/O error) is a closed pipe
(``BrokenPipeError``): the command stops as for ``| head -1``, exit 141, outputs already
committed or not started. A stderr that cannot take more is given up: the messages are lost,
the job goes on and its status says how it ended (``2> /dev/full`` stopped ``solve`` at its
first progress line). ``docs/robustness.md``, "Streams, locale and signals".
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
from typing import Any, TextIO

from armcal.base.escaping import terminal_text

#: Errors of a write that say the stream can take no more.
_GONE = {errno.EPIPE, errno.ENOSPC, errno.EIO, errno.EBADF, errno.EDQUOT, errno.EFBIG}


class _Guarded:
    """A text stream that shows control characters escaped, and whose failed writes are a
    closed pipe (stdout) or given up (stderr)."""

    def __init__(self, stream: TextIO, give_up: bool) -> None:
        self._stream = stream
        self._give_up = give_up

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)

    def write(self, text: str) -> int:
        return self._guard(self._stream.write, terminal_text(text))

    def flush(self) -> None:
        self._guard(self._stream.flush)

    def _guard(self, call: Any, *args: Any) -> Any:
        try:
            return call(*args)
        except OSError as err:
            if err.errno not in _GONE:
                raise
            drop(self._stream)
            if self._give_up:
                return 0
            raise BrokenPipeError(errno.EPIPE, "stdout closed or full") from None


def drop(stream: TextIO) -> None:
    """What is left for ``stream`` goes to /dev/null, so the interpreter's exit does not print
    an error as it flushes."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)


def guard_standard_streams() -> None:
    """Escape control characters and what the locale cannot encode, and guard stdout and
    stderr (the program only)."""
    for name, give_up in (("stdout", False), ("stderr", True)):
        stream = getattr(sys, name)
        with contextlib.suppress(AttributeError, ValueError, OSError):
            stream.reconfigure(errors="backslashreplace")
        if not isinstance(stream, _Guarded):
            setattr(sys, name, _Guarded(stream, give_up))
