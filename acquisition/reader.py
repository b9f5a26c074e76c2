"""Reading encoders that fail and come back: the one open-read-reopen loop every face uses.

The capture runner, the TUI's live screen and ``armcal encoders`` all read through a
:class:`ReopeningReader`. It opens the source, reads it, and when reads keep failing closes it and
opens a new one (:class:`~armcal.acquisition.giveup.GiveUpRule`), every ``reopen_interval_s``
while opening fails. What it hands out is a :class:`Reading`: a sample, or the fault incident of
a failed read or open. Incidents are carried across reopens, so one fault is one incident
however many reads, reopens and failed opens see it: a reopened source continues its
predecessor's ongoing incidents, and an open that fails for the same reason as an incident still
going on (a silent encoder that does not answer the SDO reads of the reopen either) is that
incident. Encoders that give no sample within ``answer_timeout_s`` of the start never answered:
:func:`never_answered`, the one error every face raises for it.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Self

from armcal.acquisition.giveup import GiveUpRule
from armcal.base.errors import NoAnswerError
from armcal.drivers.base import EncoderSource, FaultEvent, Sample
from armcal.drivers.errors import DriverError

#: Seconds after the start within which encoders must give a sample, else they never answered.
DEFAULT_ANSWER_TIMEOUT_S = 10.0
#: Seconds without a good sample after which a capture gives the encoders up (exit 3).
DEFAULT_GIVE_UP_S = 20.0


def never_answered(answer_timeout_s: float, last_error: DriverError | None) -> NoAnswerError:
    """The encoders gave no good sample within ``answer_timeout_s`` of the first open: what
    every reader raises then, naming the latest error."""
    last = f": {last_error}" if last_error is not None else ""
    return NoAnswerError(
        f"the encoders gave no good sample within {answer_timeout_s:g} s of opening{last}"
    )


@dataclass(frozen=True)
class Reading:
    """One attempt to read: a sample (None when the read or the open failed) and the fault
    events to show and record (the sample's own, or the incident the failure belongs to, or the
    end of failed opens); every incident counted so far by kind, across reopens."""

    sample: Sample | None
    faults: tuple[FaultEvent, ...]
    fault_counts: dict[str, int]

    @property
    def fault(self) -> FaultEvent | None:
        """The incident of a failed read or open (None when a sample came)."""
        return self.faults[-1] if self.sample is None and self.faults else None


class ReopeningReader:
    """Reads ``open_source()``'s encoders, reopening them when they stay failed.

    :param read_timeout_s: longest one read blocks (bounds the reaction to ``stop``).
    :param reopen_after_s: failing reads for this long close the source (``GiveUpRule``).
    :param reopen_interval_s: wait between failed opens.
    :param answer_timeout_s: no sample this long after the first open raises ``NoAnswerError``
        (None: wait for ever).
    :param stop: cuts the wait between failed opens short.
    """

    def __init__(
        self,
        open_source: Callable[[], EncoderSource],
        *,
        read_timeout_s: float = 0.5,
        reopen_after_s: float = 3.0,
        reopen_interval_s: float = 1.0,
        answer_timeout_s: float | None = None,
        stop: threading.Event | None = None,
    ) -> None:
        self._open_source = open_source
        self.read_timeout_s = read_timeout_s
        self.reopen_interval_s = reopen_interval_s
        self.answer_timeout_s = answer_timeout_s
        self._stop = stop if stop is not None else threading.Event()
        self._give_up = GiveUpRule(reopen_after_s)
        self._source: EncoderSource | None = None
        #: The source closed to be reopened: its ongoing incidents go on in the next one.
        self._previous: EncoderSource | None = None
        #: Failed first opens (no source before them to carry the incident), by kind and joint.
        self._first_open_failures: dict[tuple[str, int | None], FaultEvent] = {}
        #: When the first open was tried: the answer timeout counts from it, not from the
        #: reader's creation (a runner compiles its kernels in between).
        self._started_s: float | None = None
        #: A sample has come since the start.
        self.answered = False
        #: The latest error of a read or an open (what a NoAnswerError names).
        self.last_error: DriverError | None = None
        #: Sources opened after the first.
        self.reopened = 0
        self._counted: set[int] = set()
        self._counts: collections.Counter[str] = collections.Counter()

    @property
    def source(self) -> EncoderSource | None:
        """The open source (None while it is being reopened)."""
        return self._source

    @property
    def fault_counts(self) -> dict[str, int]:
        """Incidents seen since the start, by kind, each counted once across reopens."""
        return dict(self._counts)

    def open(self) -> Self:
        """Open the first source now, its failure raised (a caller that does not wait for the
        encoders); :meth:`read` opens it otherwise.

        :raises DriverError: it cannot be opened.
        """
        if self._source is None:
            self._start()
            self._source = self._open_source()
        return self

    def read(self) -> Reading:
        """One attempt: open the source if none is open, then read it.

        :raises NoAnswerError: with ``answer_timeout_s``, no sample in that time from the first
            open.
        """
        started_s = self._start()
        timeout_s = None if self.answered else self.answer_timeout_s
        if timeout_s is not None and time.monotonic() - started_s >= timeout_s:
            raise never_answered(timeout_s, self.last_error)
        ended: tuple[FaultEvent, ...] = ()
        if self._source is None:
            try:
                self._source = self._reopen()
            except DriverError as err:
                failure = self._open_failed(err)
                self._stop.wait(self.reopen_interval_s)
                return self._reading(None, (failure,))
            ended = self._end_first_open_failures()
        try:
            sample = self._source.read(self.read_timeout_s)
        except DriverError as err:
            return self._reading(None, (*ended, self._read_failed(err)))
        self._give_up.reset()
        self.answered = True
        return self._reading(sample, (*ended, *sample.events))

    def close(self) -> None:
        """Close the source; safe to call twice."""
        if self._source is not None:
            self._source.close()
            self._source = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _start(self) -> float:
        """The time of the first open, now if this is it."""
        if self._started_s is None:
            self._started_s = time.monotonic()
        return self._started_s

    def _reopen(self) -> EncoderSource:
        source = self._open_source()
        if self._previous is not None:
            source.continue_incidents(self._previous)
            self._previous = None
            self.reopened += 1
        self._give_up.reset()
        return source

    def _open_failed(self, err: DriverError) -> FaultEvent:
        """The incident of a failed open: one still going on in the source it replaces when it
        is of the same kind on the same joint, else the failed opens' own (one in a row)."""
        self.last_error = err
        if self._previous is not None:
            return self._previous.record_fault(err)  # carried on by continue_incidents
        key = (err.kind, getattr(err, "joint", None))
        if key not in self._first_open_failures:
            self._first_open_failures[key] = FaultEvent.from_error(err)
        return self._first_open_failures[key]

    def _end_first_open_failures(self) -> tuple[FaultEvent, ...]:
        now_s = time.time()
        ended = tuple(f.ended(now_s) for f in self._first_open_failures.values())
        self._first_open_failures.clear()
        return ended

    def _read_failed(self, err: DriverError) -> FaultEvent:
        assert self._source is not None
        self.last_error = err
        fault = self._source.record_fault(err)  # the incident the read recorded it as
        if self._give_up.failed(err):
            self._source.close()
            self._previous, self._source = self._source, None
        return fault

    def _reading(self, sample: Sample | None, faults: Iterable[FaultEvent]) -> Reading:
        faults = tuple(faults)
        for fault in faults:
            if fault.incident not in self._counted:
                self._counted.add(fault.incident)
                self._counts[fault.kind] += 1
        return Reading(sample, faults, self.fault_counts)
