"""SIGTERM ends a command the way Ctrl-C does: the journal saved, a message, its own status.

:func:`handling_sigterm` turns SIGTERM into :class:`Terminated`, a ``KeyboardInterrupt``, so
every ``except KeyboardInterrupt``/``finally`` that saves the journal on Ctrl-C runs for it too;
:func:`received` tells the command line which of the two it was (exit 143, not 130).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

_received = threading.Event()


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when SIGTERM arrives."""


def received() -> bool:
    """True once SIGTERM arrived during :func:`handling_sigterm`."""
    return _received.is_set()


def _raise(signum: int, frame: FrameType | None) -> None:
    _received.set()
    raise Terminated()


@contextlib.contextmanager
def handling_sigterm() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` in the main thread inside the block (main thread only)."""
    _received.clear()
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def signals_held() -> Iterator[list[int]]:
    """Ctrl-C and SIGTERM held back inside the block and delivered at its end, so the outputs a
    job commits together are all written, and no signal lands inside a library that would turn
    it into an error of its own (matplotlib made a ValueError of one). Yields the signals held
    so far (the block may stop early when one came). Main thread only; elsewhere a no-op. When
    the block fails, its error is what the job reports, and a held signal is dropped."""
    pending: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield pending
        return

    def hold(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)

    previous = {sig: signal.signal(sig, hold) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield pending
    except BaseException:
        pending.clear()
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
    if pending:
        signal.raise_signal(pending[0])
