"""A command's event stream, held where both its ends can be seen (``docs/events.md``).

:func:`armcal.cli.main` makes one :class:`JobEvents` per run and passes it to the command's
``run``; a command with events starts the stream (:meth:`JobEvents.start`), and ``main`` ends
it with the exit status and the error (:meth:`JobEvents.end`): every stream ends with ``end``,
also for a job refused before its events began.
"""

from __future__ import annotations

import sys

from armcal.base import streams
from armcal.events import Emitter, Event, EventCallback, human_text, json_lines


class JobEvents:
    """The job's events: human text on stderr, and JSON lines on stdout when ``json``."""

    def __init__(self, command: str, *, json: bool) -> None:
        self.command = command
        self.json = json
        self._emitter: Emitter | None = None

    def start(self) -> Emitter:
        """Begin the stream (its ``start`` event); the emitter the job's events go to."""
        text = human_text(sys.stderr)
        callback: EventCallback = text
        if self.json:
            lines = json_lines(sys.stdout)

            def both(event: Event) -> None:
                lines(event)
                text(event)

            callback = both
        self._emitter = Emitter(callback, self.command)
        return self._emitter

    def end(self, status: int, error: str | None) -> None:
        """The ``end`` event: on the started stream (a closed stdout then drops what is left
        for it), or with ``json`` a ``start`` and ``end`` on stdout for a job refused before
        its events began."""
        if self._emitter is not None:
            try:
                self._emitter.emit("end", status=status, error=error)
            except BrokenPipeError:
                streams.drop(sys.stdout)
        elif self.json:
            Emitter(json_lines(sys.stdout), self.command).emit("end", status=status, error=error)
