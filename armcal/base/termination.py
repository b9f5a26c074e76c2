"""A terminating signal ends a command the way Ctrl-C does: the journal saved, partial outputs
removed, the lock released, a message, exit 128 + N.

:data:`TERMINATING` lists every signal whose default action is to end the process and that a
program may catch: SIGTERM, and also SIGHUP (the terminal closed), SIGUSR1, SIGUSR2, SIGALRM and
the rest, which used to end armcal at once (exit 129, an empty report folder and the ``.lock``
left). :func:`handling_termination` turns each into :class:`Terminated`, a ``KeyboardInterrupt``,
so every ``except KeyboardInterrupt``/``finally`` that saves the journal on Ctrl-C runs for it
too; :func:`received` tells the face which signal it was. The TUI uses the same list.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator, Mapping
from types import FrameType

#: Signals whose default action is to terminate the process (``signal(7)``, "Term"), that a
#: program may catch. SIGINT is Ctrl-C (``KeyboardInterrupt``); SIGPIPE is ignored by Python
#: (a closed pipe is a ``BrokenPipeError``); signals that dump core are left to their default.
TERMINATING: tuple[signal.Signals, ...] = tuple(
    getattr(signal, name)
    for name in (
        "SIGTERM",
        "SIGHUP",
        "SIGUSR1",
        "SIGUSR2",
        "SIGALRM",
        "SIGVTALRM",
        "SIGPROF",
        "SIGIO",
        "SIGPWR",
        "SIGSTKFLT",
    )
    if hasattr(signal, name)
)

_received: list[int] = []


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when one of :data:`TERMINATING` arrives."""


def received() -> int | None:
    """The signal number of the first terminating signal received during
    :func:`handling_termination`, or None."""
    return _received[0] if _received else None


def describe(signum: int) -> str:
    """``"SIGHUP"`` for a signal number."""
    return signal.Signals(signum).name


def exit_status(signum: int) -> int:
    """128 + N, as a shell reports a process a signal ended."""
    return 128 + signum


def _raise(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    raise Terminated()


@contextlib.contextmanager
def handling_termination() -> Iterator[None]:
    """Each of :data:`TERMINATING` raises :class:`Terminated` in the main thread inside the
    block (main thread only; elsewhere a no-op)."""
    _received.clear()
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, _raise) for sig in TERMINATING}
    try:
        yield
    finally:
        _restore(previous)


def ignore_from_now() -> None:
    """Ctrl-C and every terminating signal ignored: the program's status is decided and every
    output written (the interpreter's exit must not turn it into 130 or 128 + N)."""
    for sig in (signal.SIGINT, *TERMINATING):
        signal.signal(sig, signal.SIG_IGN)


def _restore(previous: Mapping[signal.Signals, signal._HANDLER]) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, signal.SIG_DFL if handler is None else handler)


@contextlib.contextmanager
def signals_held() -> Iterator[list[int]]:
    """Ctrl-C and the terminating signals held back inside the block and delivered at its end,
    so the outputs a job commits together are all written, and no signal lands inside a library
    that would turn it into an error of its own (matplotlib made a ValueError of one). Yields
    the signals held so far (the block may stop early when one came). Main thread only;
    elsewhere a no-op. When the block fails, its error is what the job reports, and a held
    signal is dropped."""
    pending: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield pending
        return

    def hold(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)

    previous = {sig: signal.signal(sig, hold) for sig in (signal.SIGINT, *TERMINATING)}
    try:
        yield pending
    except BaseException:
        pending.clear()
        raise
    finally:
        _restore(previous)
    if pending:
        signal.raise_signal(pending[0])
