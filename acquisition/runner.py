"""The headless runner: encoder source -> capture state machine -> journal, until done or stopped.

:meth:`AcquisitionRunner.run` blocks (it reads the encoders); a UI runs it in a worker thread and
talks to it only through the thread-safe :meth:`~AcquisitionRunner.stop`,
:meth:`~AcquisitionRunner.confirm_seat`, :meth:`~AcquisitionRunner.select_seat`,
:meth:`~AcquisitionRunner.next_seat` and :meth:`~AcquisitionRunner.undo_last`, which queue a
request and return at once. The ``progress`` callback is called on the runner's thread with a
snapshot; other threads read the snapshots, never the machine itself.

The encoders are read through :class:`armcal.acquisition.reader.ReopeningReader`, the one
open-read-reopen loop: hardware that never answers (with ``answer_timeout_s``) ends the run with
:class:`armcal.base.errors.NoAnswerError`; faults after the first good sample are reported and
reading goes on, a source that stays failed is closed and reopened, and one fault is one incident
across reopens (:class:`armcal.drivers.base.FaultEvent`: recorded, counted and shown once, by
its incident number). When no good sample (a pose with no encoder flagged but RECOVERED; faults
between poses do not count) has come for ``give_up_s`` (and the bus is not lost: the source
waits for it), the run ends with
:class:`~armcal.base.errors.NoAnswerError` too, naming the latest fault: an encoder silent for
good is not waited for for ever.
The journal is saved after every capture and every rejection, and on the way out, Ctrl-C included.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from armcal.acquisition.capture import CaptureMachine, CaptureState, Progress
from armcal.acquisition.capture_events import CaptureEvent, EventKind
from armcal.acquisition.journal import Journal
from armcal.acquisition.reader import DEFAULT_GIVE_UP_S, ReopeningReader
from armcal.acquisition.seatbook import compile_kernels
from armcal.base.clock import utc_now
from armcal.base.errors import NoAnswerError
from armcal.drivers.base import LOST, EncoderSource, EncoderStatus, FaultEvent

#: ``progress(snapshot, events)``: called after every sample that produced events, and at most
#: every ``progress_interval_s`` otherwise.
ProgressCallback = Callable[[Progress, Sequence[CaptureEvent]], None]
#: ``guide(machine, events) -> more events``: called on the runner's thread after every read
#: with what the machine said (often nothing); it may prompt, or end the capture with
#: ``machine.finish`` (:class:`armcal.acquisition.guidance.Guide`).
GuideCallback = Callable[[CaptureMachine, Sequence[CaptureEvent]], list[CaptureEvent]]


@dataclass(frozen=True)
class RunResult:
    """How a run ended."""

    complete: bool
    interrupted: bool
    poses: int
    duplicates: int
    faults: int
    reopened: int


class AcquisitionRunner:
    """Runs one acquisition session.

    :param open_source: opens (and reopens) the encoder source; raises ``DriverError``.
    :param machine: the capture state machine, already holding the journal's poses.
    :param journal: where everything is recorded.
    :param read_timeout_s: longest a read blocks (bounds the reaction to :meth:`stop`).
    :param stop: the event that ends the run when set (a caller's cancel); :meth:`stop` sets it.
    :param answer_timeout_s: a source with no good sample this long after the start raises
        ``NoAnswerError``; the first open is then retried like a reopen. None: wait for ever,
        and a first open that fails raises its error at once (the caller retries).
    """

    def __init__(
        self,
        open_source: Callable[[], EncoderSource],
        machine: CaptureMachine,
        journal: Journal,
        *,
        progress: ProgressCallback | None = None,
        guide: GuideCallback | None = None,
        read_timeout_s: float = 0.5,
        reopen_after_s: float = 3.0,
        reopen_interval_s: float = 1.0,
        progress_interval_s: float = 0.1,
        give_up_s: float = DEFAULT_GIVE_UP_S,
        stop: threading.Event | None = None,
        answer_timeout_s: float | None = None,
    ) -> None:
        self.machine = machine
        self.journal = journal
        self._progress = progress
        #: Called after every read (:data:`GuideCallback`); may be set until :meth:`run`.
        self.guide = guide
        self.progress_interval_s = progress_interval_s
        self._stop = stop if stop is not None else threading.Event()
        self._reader = ReopeningReader(
            open_source,
            read_timeout_s=read_timeout_s,
            reopen_after_s=reopen_after_s,
            reopen_interval_s=reopen_interval_s,
            answer_timeout_s=answer_timeout_s,
            stop=self._stop,
        )
        self._requests: queue.SimpleQueue[Callable[[float], list[CaptureEvent]]] = (
            queue.SimpleQueue()
        )
        self._next_progress_s = 0.0
        self.give_up_s = give_up_s
        #: Seconds spent reading the encoders since the latest good sample (time the runner
        #: itself was busy, a first kernel compiled or a forecast on a slow host, is not theirs),
        #: and the latest fault.
        self._waited_s = 0.0
        self._last_fault: FaultEvent | None = None
        self._confirmations_ended = False

    # --- thread-safe requests ---------------------------------------------------------------

    def stop(self) -> None:
        """Ask the run to end after the current read (returns at once)."""
        self._stop.set()

    def confirm_seat(self) -> None:
        """The operator says the probe is seated (returns at once)."""
        self._requests.put(self.machine.confirm_seat)

    def select_seat(self, seat: str, *, seated: bool = True) -> None:
        """The operator says the probe is now in ``seat``, or (``seated=False``) going there
        and to be confirmed (returns at once)."""
        self._requests.put(lambda t: self.machine.select_seat(seat, t, seated=seated))

    def next_seat(self, *, seated: bool = True) -> None:
        self._requests.put(lambda t: self.machine.next_seat(t, seated=seated))

    def confirmations_ended(self) -> None:
        """No seat confirmation can come any more (the operator's stdin ended): the run stops
        as soon as a seat waits for one, instead of waiting for ever (returns at once)."""
        self._requests.put(self._no_more_confirmations)

    def _no_more_confirmations(self, timestamp_s: float) -> list[CaptureEvent]:
        self._confirmations_ended = True
        return []

    def undo_last(self) -> None:
        """Take the latest pose back, in the machine and the journal (returns at once)."""
        self._requests.put(self.machine.undo_last)

    # --- the loop ---------------------------------------------------------------------------

    def run(self) -> RunResult:
        """Read, judge and record until every seat is full, :meth:`stop` or Ctrl-C.

        :raises DriverError: without ``answer_timeout_s``, the source cannot be opened at the
            start (later failures are reported and retried).
        :raises NoAnswerError: with ``answer_timeout_s``, no good sample in that time; and no
            good sample for ``give_up_s`` later on (the journal is saved).
        """
        compile_kernels(self.machine.nominal)  # before the encoders are read, not while
        if self._reader.answer_timeout_s is None:
            self._reader.open()  # its failure raised: the caller retries
        self._waited_s = 0.0
        interrupted = False
        try:
            self._emit(self.machine.begin(time.time()))
            while not self._stop.is_set() and not self._done():
                self._step()
        except KeyboardInterrupt:
            interrupted = True
        finally:
            self._reader.close()
            if self._done():
                self.journal.completed_utc = utc_now()  # finished: never resumed silently
            if self._reader.answered or self.journal.path.exists():  # else nothing to keep
                self.journal.save()
        return RunResult(
            complete=self._done(),
            interrupted=interrupted,
            poses=len(self.journal.poses),
            duplicates=len(self.journal.duplicates),
            faults=sum(self.journal.fault_counts.values()),
            reopened=self._reader.reopened,
        )

    def _done(self) -> bool:
        return self.machine.state is CaptureState.DONE

    def _step(self) -> None:
        while not self._requests.empty():
            self._emit(self._requests.get()(time.time()))
        if self._confirmations_ended and self.machine.state is CaptureState.WAIT_SEAT:
            seat = self.machine.seat
            text = (
                f"stdin ended (EOF) while seat {seat} waits for Enter: stopping; run it from "
                "a terminal, or with --seat-change auto"
            )
            self._emit([CaptureEvent(EventKind.STALLED, text, time.time(), seat)])
            self._stop.set()
            return
        fault = self._last_fault
        bus_lost = fault is not None and fault.kind == LOST and fault.end_s is None
        if self._waited_s >= self.give_up_s and not bus_lost:  # a lost bus is waited for, said so
            raise NoAnswerError(
                f"no good sample from the encoders for {self.give_up_s:g} s (latest fault: "
                f"{fault.message if fault else 'none reported'}); check the encoders' power, "
                "wiring and bus, then run the same command to continue from the journal"
            )
        read_s = time.monotonic()
        reading = self._reader.read()
        self._waited_s += time.monotonic() - read_s
        events: list[CaptureEvent] = []
        for fault in reading.faults:
            events += self._record_fault(fault)
        sample = reading.sample
        if sample is not None:
            if not any(s & ~EncoderStatus.RECOVERED for s in sample.status):
                self._waited_s = 0.0  # the encoders answer (faults between or not)
            events += self.machine.feed(sample)
        self._emit(events)

    @property
    def reopened(self) -> int:
        """Sources opened after the first."""
        return self._reader.reopened

    @property
    def reopen_interval_s(self) -> float:
        """The wait between failed opens."""
        return self._reader.reopen_interval_s

    def _record_fault(self, fault: FaultEvent) -> list[CaptureEvent]:
        """Journal every event; the machine hears of (and shows) each incident once, and of
        the end of a lost bus ("bus back")."""
        self._last_fault = fault
        if fault.kind == LOST:  # waited for while lost; the encoders get their time again after
            self._waited_s = 0.0
        if self.journal.add_fault(fault):
            return self.machine.fault(fault)
        if fault.kind == LOST and fault.end_s is not None:
            return self.machine.bus_back(fault)
        return []

    def _emit(self, events: list[CaptureEvent]) -> None:
        if self.guide is not None:
            events = [*events, *self.guide(self.machine, events)]
        changed = False
        for event in events:
            if event.pose is not None:
                self.journal.add_pose(event.pose)
                changed = True
            if event.rejection is not None:
                self.journal.add_rejection(event.rejection)
                changed = True
            if event.undone is not None:
                self.journal.undo_pose(event.undone)
                changed = True
        if changed:
            self.journal.save()
        if self._progress is None:
            return
        now_s = time.monotonic()
        if events or now_s >= self._next_progress_s:
            self._next_progress_s = now_s + self.progress_interval_s
            self._progress(self.machine.progress(), events)
