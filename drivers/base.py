"""The encoder-source base class and the sample it delivers.

Backends implement three hooks (``_open_internal``, ``_read_internal``, ``_close_internal``);
the public ``open``/``read``/``stream``/``close`` are written once here, so state checks, fault
bookkeeping and the retry-until-deadline rule are the same for CAN, serial and anything added
later.
"""

from __future__ import annotations

import collections
import enum
import itertools
import logging
import math
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Self

import numpy as np

from armcal.drivers.errors import DriverError, DriverStateError

log = logging.getLogger(__name__)

N_JOINTS = 6
#: Seconds ``read`` waits for a coherent sample unless told otherwise.
DEFAULT_TIMEOUT_S = 0.5


class EncoderStatus(enum.Flag):
    """Per-encoder status of a delivered sample. A delivered position is always valid."""

    OK = 0
    #: The encoder reports a warning (not an alarm): the position is valid but look at it.
    WARNING = enum.auto()
    #: No heartbeat within the configured timeout, although the position arrived.
    HEARTBEAT_LATE = enum.auto()
    #: First sample from this encoder after it was lost, rebooted or its port reopened.
    RECOVERED = enum.auto()


#: Incident kind of a bus or port that went away (:class:`~armcal.drivers.errors.LinkLostError`),
#: how its message begins, and how the message of its end begins.
LOST = "lost"
LOST_PREFIX = "bus lost: "
BACK_PREFIX = "bus back "

#: Incident numbers, unique in this process (so across a source's reopens too).
_incident_numbers = itertools.count(1)


@dataclass(frozen=True)
class FaultEvent:
    """One fault incident seen by a source, or a later state of it; kept even when a retry hid
    it from ``read``.

    An incident is one fault condition (a kind, on one joint or none) from its first sighting
    until a read begun after that delivers a sample: a silent encoder for 2 s is one incident
    however many polls or reads see it. Every event of one incident carries the same
    ``incident`` number; count incidents, not events. The event that ends it has ``end_s`` set.
    """

    #: Wall-clock time of this event (s since the epoch, the clock of python-can timestamps).
    timestamp_s: float
    #: Incident kind: "silent", "late", "frame", "crc", "alarm", "bus", "lost" (the bus or port
    #: itself went), "host-timing", "open", "closed" (``DriverError.kind`` of the error).
    kind: str
    message: str
    #: 1-based joint number when one encoder is to blame, None when none is (host-timing) or
    #: several are.
    joint: int | None = None
    #: CANopen node ID or Modbus address of that joint.
    node: int | None = None
    #: Identity of the incident: unique in the process.
    incident: int = 0
    #: When the incident began, and ended (None while it lasts); s since the epoch.
    start_s: float = math.nan
    end_s: float | None = None
    #: Retrying cannot clear it (the source is closed and reopened).
    permanent: bool = False
    #: Name of the error class, e.g. ``"EncoderTimeoutError"``.
    error: str = ""

    def __post_init__(self) -> None:
        if math.isnan(self.start_s):
            object.__setattr__(self, "start_s", self.timestamp_s)

    @classmethod
    def from_error(cls, err: DriverError, timestamp_s: float | None = None) -> FaultEvent:
        """A new incident for ``err``."""
        timestamp_s = time.time() if timestamp_s is None else timestamp_s
        return cls(
            timestamp_s=timestamp_s,
            kind=err.kind,
            message=str(err),
            joint=getattr(err, "joint", None),
            node=getattr(err, "node", None),
            incident=next(_incident_numbers),
            permanent=err.permanent,
            error=type(err).__name__,
        )

    @property
    def key(self) -> tuple[str, int | None]:
        """What makes two sightings one incident while it lasts: kind and joint."""
        return self.kind, self.joint

    def ended(self, end_s: float) -> FaultEvent:
        """This incident, ended at ``end_s``; a lost bus says it is back."""
        message = self.message
        if self.kind == LOST:
            lost = message.removeprefix(LOST_PREFIX)
            message = f"{BACK_PREFIX}after {end_s - self.start_s:.1f} s (it was {lost})"
        return replace(self, timestamp_s=end_s, end_s=end_s, message=message)


@dataclass(frozen=True)
class Sample:
    """Six joint angles that belong together, with when and how they were measured."""

    #: CAN: the SYNC's bus timestamp; serial: the poll midpoint (s since the epoch).
    timestamp_s: float
    #: Joint angles in degrees, shape (6,), wrapped to [-180, 180).
    angles_deg: np.ndarray
    #: Raw encoder positions in counts, before direction and offset.
    counts: tuple[int, ...]
    status: tuple[EncoderStatus, ...]
    #: CAN only: the SYNC counter byte this sample answered (1..overflow).
    sync_counter: int | None = None
    #: Serial only: when the first request went out and the last answer came in (s, epoch).
    poll_start_s: float | None = None
    poll_end_s: float | None = None
    #: Faults recorded since the previous delivered sample.
    events: tuple[FaultEvent, ...] = field(default=())


def wrap_deg(angles_deg: np.ndarray | float) -> np.ndarray:
    """Angles (deg) wrapped to [-180, 180): how a single-turn encoder reports a joint."""
    return (np.asarray(angles_deg) + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class JointScaling:
    """Counts to degrees for the six joints: ``direction * counts * 360 / cpr + offset_deg``."""

    counts_per_rev: tuple[int, ...]
    direction: tuple[int, ...] = (1,) * N_JOINTS
    offset_deg: tuple[float, ...] = (0.0,) * N_JOINTS

    def to_degrees(self, counts: Sequence[int]) -> np.ndarray:
        raw = np.asarray(counts, dtype=np.int64) % np.asarray(self.counts_per_rev, dtype=np.int64)
        deg = np.asarray(self.direction) * raw * (360.0 / np.asarray(self.counts_per_rev))
        return wrap_deg(deg + np.asarray(self.offset_deg))


class EncoderSource:
    """Base of every encoder source: open, read coherent samples, close.

    Subclasses call ``super().__init__`` first, store their settings, and implement the hooks.
    ``read`` keeps asking the backend until ``timeout_s`` runs out, records every fault it sees
    as a :class:`FaultEvent` incident, and only then raises the last one; a fault marked
    ``permanent`` is raised at once.
    """

    #: How many recent fault events ``events`` keeps.
    MAX_EVENTS = 1000

    def __init__(self, scaling: JointScaling) -> None:
        self.scaling = scaling
        self._open = False
        self._lock = threading.Lock()
        self._events: collections.deque[FaultEvent] = collections.deque(maxlen=self.MAX_EVENTS)
        self._pending: list[FaultEvent] = []
        #: Incidents not yet ended, by :attr:`FaultEvent.key`, with when (monotonic s) each
        #: was seen first: host clock, since backends' sample timestamps need not be.
        self._ongoing: dict[tuple[str, int | None], tuple[FaultEvent, float]] = {}
        #: Fault incidents seen since this object was made, by kind (each counted once).
        self.fault_counts: collections.Counter[str] = collections.Counter()
        #: Samples delivered by ``read`` since open.
        self.samples_read = 0

    # --- public API -----------------------------------------------------------------------

    @property
    def is_open(self) -> bool:
        return self._open

    @property
    def events(self) -> tuple[FaultEvent, ...]:
        """The most recent fault events (at most ``MAX_EVENTS``), oldest first."""
        with self._lock:
            return tuple(self._events)

    def open(self) -> Self:
        """Connect to the encoders; returns self so ``with source.open():`` reads well.

        :raises DriverInitError: the bus or port cannot be opened or an encoder disagrees
            with the configuration.
        """
        if self._open:
            return self
        self._open_internal()
        self._open = True
        return self

    def close(self) -> None:
        """Disconnect; safe to call any number of times."""
        if not self._open:
            return
        self._open = False
        self._close_internal()

    def read(self, timeout_s: float = DEFAULT_TIMEOUT_S) -> Sample:
        """Return the next coherent sample, retrying through transient faults until the deadline.

        :param timeout_s: seconds to wait in total.
        :raises DriverStateError: the source is not open.
        :raises EncoderTimeoutError: an encoder did not answer (names joint and node/address).
        :raises FrameError, EncoderFaultError, BusError, PortLostError, HostTimingError: the
            last fault seen when no coherent sample arrived in time, or a permanent one.
        """
        self._check_open()
        started_s = time.monotonic()
        deadline = started_s + timeout_s
        while True:
            remaining_s = max(deadline - time.monotonic(), 0.0)
            try:
                sample = self._read_internal(remaining_s)
            except DriverError as err:
                self.record_fault(err)
                if err.permanent or time.monotonic() >= deadline or not self._open:
                    raise
                continue
            events = self._deliver_events(started_s)
            self.samples_read += 1
            return sample if not events else _with_events(sample, events)

    def stream(self, timeout_s: float = DEFAULT_TIMEOUT_S) -> Iterator[Sample]:
        """Yield samples until the source is closed; a fault that outlasts ``timeout_s`` raises.

        :raises DriverStateError: the source is not open when iteration starts.
        """
        self._check_open()
        while self._open:
            yield self.read(timeout_s)

    def record_fault(self, err: DriverError, timestamp_s: float | None = None) -> FaultEvent:
        """Record a fault; returns its incident, new or ongoing. Thread-safe (receive threads).

        A fault of the same kind on the same joint as an ongoing incident is that incident: it
        is neither counted nor delivered again.
        """
        with self._lock:
            ongoing = self._ongoing.get((err.kind, getattr(err, "joint", None)))
            if ongoing is not None:
                return ongoing[0]
            event = FaultEvent.from_error(err, timestamp_s)
            log.debug("fault incident %d: %s", event.incident, event.message)
            self._ongoing[event.key] = event, time.monotonic()
            self._events.append(event)
            self._pending.append(event)
            self.fault_counts[event.kind] += 1
        return event

    def continue_incidents(self, previous: EncoderSource) -> None:
        """Carry on ``previous``'s ongoing incidents: this source reopens the same encoders.

        A fault that outlasts a reopen is one interruption: the same kind on the same joint is
        that incident (not counted again here, since ``previous`` counted it), and this source's
        first sample ends it. A permanent fault is not carried: the reopen was its remedy.
        """
        with previous._lock:
            ongoing = [event for event, _ in previous._ongoing.values() if not event.permanent]
        with self._lock:
            for event in ongoing:
                self._ongoing.setdefault(event.key, (event, -math.inf))  # before any read

    def _deliver_events(self, read_started_s: float) -> tuple[FaultEvent, ...]:
        """The events the sample of a read begun at ``read_started_s`` (monotonic) carries:
        incidents begun since the last sample, and the end of every incident seen first before
        that read began (this sample proves it over)."""
        end_s = time.time()
        with self._lock:
            for key, (event, seen_s) in list(self._ongoing.items()):
                if seen_s >= read_started_s:
                    continue
                del self._ongoing[key]
                ended = event.ended(end_s)
                self._events.append(ended)
                if event in self._pending:  # begun and ended between two samples: one event
                    self._pending[self._pending.index(event)] = ended
                else:
                    self._pending.append(ended)
            events, self._pending = tuple(self._pending), []
        return events

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_open", False):
            log.warning("%s was not properly closed", type(self).__name__)

    # --- hooks for backends -----------------------------------------------------------------

    def _open_internal(self) -> None:
        raise NotImplementedError

    def _read_internal(self, timeout_s: float) -> Sample:
        """Return one coherent sample within ``timeout_s`` or raise a :class:`DriverError`.

        ``read`` records the error and calls again until its deadline, unless the error is
        marked ``permanent`` (retrying cannot clear it): then it is raised at once.
        """
        raise NotImplementedError

    def _close_internal(self) -> None:
        raise NotImplementedError

    def _check_open(self) -> None:
        """Raises :exc:`DriverStateError` if not open; call it in every I/O method."""
        if not self._open:
            raise DriverStateError()


class Backoff:
    """Waits between attempts to reopen a lost bus or port: ``first_s``, doubling up to
    ``most_s``, so a pulled adapter costs little and a replugged one is found soon."""

    def __init__(self, first_s: float, most_s: float = 2.0) -> None:
        self.first_s = first_s
        self.most_s = max(most_s, first_s)
        self._next_s = first_s

    def next_s(self) -> float:
        """The wait before the next attempt (each call doubles the one after)."""
        wait_s, self._next_s = self._next_s, min(2 * self._next_s, self.most_s)
        return wait_s

    def reset(self) -> None:
        """The bus is back: the next loss starts with ``first_s`` again."""
        self._next_s = self.first_s


def _with_events(sample: Sample, events: tuple[FaultEvent, ...]) -> Sample:
    return replace(sample, events=events)


def same_encoders(a: Sequence[int | None] | None, b: Sequence[int | None] | None) -> bool:
    """Two sets of six serial numbers are of the same arm: False only when both name a
    serial number for some joint and they differ."""
    if a is None or b is None:
        return True
    return all(x is None or y is None or x == y for x, y in zip(a, b, strict=True))
