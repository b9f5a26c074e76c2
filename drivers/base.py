"""The encoder-source base class and the sample it delivers.

Backends implement three hooks (``_open_internal``, ``_read_internal``, ``_close_internal``);
the public ``open``/``read``/``stream``/``close`` are written once here, so state checks, fault
bookkeeping and the retry-until-deadline rule are the same for CAN, serial and anything added
later.
"""

from __future__ import annotations

import collections
import enum
import logging
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Self

import numpy as np

from drivers.errors import DriverError, DriverStateError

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


@dataclass(frozen=True)
class FaultEvent:
    """One fault seen by a source; kept even when a retry hid it from ``read``."""

    #: Wall-clock time of the fault (s since the epoch, the clock of python-can timestamps).
    timestamp_s: float
    #: Name of the error class, e.g. ``"EncoderTimeoutError"``.
    kind: str
    message: str
    #: 1-based joint number, when the fault belongs to one encoder.
    joint: int | None = None
    #: CANopen node ID or Modbus address of that joint.
    node: int | None = None

    @classmethod
    def from_error(cls, err: DriverError, timestamp_s: float | None = None) -> FaultEvent:
        return cls(
            timestamp_s=time.time() if timestamp_s is None else timestamp_s,
            kind=type(err).__name__,
            message=str(err),
            joint=getattr(err, "joint", None),
            node=getattr(err, "node", None),
        )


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
    as a :class:`FaultEvent`, and only then raises the last one.
    """

    #: How many recent fault events ``events`` keeps.
    MAX_EVENTS = 1000

    def __init__(self, scaling: JointScaling) -> None:
        self.scaling = scaling
        self._open = False
        self._lock = threading.Lock()
        self._events: collections.deque[FaultEvent] = collections.deque(maxlen=self.MAX_EVENTS)
        self._pending: list[FaultEvent] = []
        #: Faults seen since open, by error class name.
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
        :raises FrameError, EncoderFaultError, BusError, PortLostError: the last fault seen when
            no coherent sample arrived in time.
        """
        self._check_open()
        deadline = time.monotonic() + timeout_s
        last_error: DriverError | None = None
        while True:
            remaining_s = max(deadline - time.monotonic(), 0.0)
            try:
                sample = self._read_internal(remaining_s)
            except DriverError as err:
                if err is last_error:
                    raise  # a backend raises the same object for a state retrying cannot change
                self.record_fault(err)
                if time.monotonic() >= deadline or not self._open:
                    raise
                last_error = err
                continue
            with self._lock:
                events, self._pending = tuple(self._pending), []
            self.samples_read += 1
            return sample if not events else _with_events(sample, events)

    def stream(self, timeout_s: float = DEFAULT_TIMEOUT_S) -> Iterator[Sample]:
        """Yield samples until the source is closed; a fault that outlasts ``timeout_s`` raises.

        :raises DriverStateError: the source is not open when iteration starts.
        """
        self._check_open()
        while self._open:
            yield self.read(timeout_s)

    def record_fault(self, err: DriverError, timestamp_s: float | None = None) -> None:
        """Count and keep a fault; thread-safe, for backends' receive threads too."""
        event = FaultEvent.from_error(err, timestamp_s)
        log.debug("fault: %s", event.message)
        with self._lock:
            self._events.append(event)
            self._pending.append(event)
            self.fault_counts[event.kind] += 1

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

        ``read`` records the error and calls again until its deadline, unless the same error
        object comes back: raise one object repeatedly for a fault that will not clear.
        """
        raise NotImplementedError

    def _close_internal(self) -> None:
        raise NotImplementedError

    def _check_open(self) -> None:
        """Raises :exc:`DriverStateError` if not open; call it in every I/O method."""
        if not self._open:
            raise DriverStateError()


def _with_events(sample: Sample, events: tuple[FaultEvent, ...]) -> Sample:
    return replace(sample, events=events)
