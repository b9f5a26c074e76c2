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
def signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back inside the block (main thread only), delivered at its end:
    the outputs a job commits together are written together, or not at all."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
