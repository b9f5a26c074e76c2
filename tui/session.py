"""What the TUI works on, and the two blocking loops its thread workers run (no Textual here).

The command line builds a :class:`Session` (a source factory, the profile, the capture and
identification settings, the files) and hands it to the app; the app never knows whether the
encoders are real or simulated. :func:`read_live` is the live view's encoder loop;
:func:`new_acquisition` is ``armcal acquire``'s capture (:class:`armcal.api.Acquisition`).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.guidance import GuidanceSettings
from armcal.acquisition.journal import SessionPlan
from armcal.acquisition.reader import ReopeningReader
from armcal.acquisition.runner import ProgressCallback
from armcal.api import Acquisition, JobContext, Source, Tolerances
from armcal.calib.identify import IdentifySettings
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference
from armcal.drivers.base import EncoderSource, FaultEvent, Sample


@dataclass(frozen=True)
class VerifyPlan:
    """A verification's seats (ones the fit did not use) and bars: ``--verify-seats``,
    ``--verify-length``."""

    capture: CaptureSettings
    lengths: tuple[LengthReference, ...] = ()

    def text(self) -> str:
        # no space inside a length: a wrapped line never splits "V1-V2" from "=300mm"
        bars = ", ".join(f"bar {r.label()}={r.length_mm:g}mm" for r in self.lengths)
        seats = ",".join(self.capture.seats)
        return f"seats {seats}, {self.capture.poses_per_seat} poses each" + (
            f"; {bars}" if bars else "; no bar"
        )


@dataclass(frozen=True)
class Session:
    """Everything the screens need; built by ``armcal tui`` from its options."""

    #: The encoders (:class:`armcal.api.Source`: opened and reopened by the screens' workers).
    source: Source
    profile: ArmProfile
    #: Parameters (27,) of the live tip and single-point error (nominal or ``--params``).
    display_params: np.ndarray
    capture: CaptureSettings
    #: What the capture does with the journal (:func:`armcal.api.plan_session`), decided by
    #: ``armcal tui`` before its encoders were set up and begun once they were
    #: (:meth:`SessionPlan.begin`: a new session's old journal archived); the capture screen
    #: resumes it (or starts the session), the identify screen identifies it.
    plan: SessionPlan
    lengths: tuple[LengthReference, ...]
    identify: IdentifySettings
    #: Parameter file the calibrate screen writes.
    out_path: Path
    #: What the result is judged against (:func:`armcal.api.judge`).
    tolerances: Tolerances = field(default_factory=Tolerances)
    #: Whose the display parameters are, as the screens name them ("nominal", "params.toml").
    display_basis: str = "nominal"
    #: The guided capture's target (um, 2 sigma; None: capture to the pose counts).
    target_um: float | None = None
    #: The records database (None: ``$ARMCAL_DB``, else the user's data directory).
    db: Path | str | None = None
    #: False: the database cannot be written (``armcal tui`` warned of it): results unrecorded.
    record: bool = True
    #: ``armcal verify``'s options after this calibration but ``--params`` (the same encoders
    #: and records database, the verification's seats and bars): the card's next command.
    verify_argv: tuple[str, ...] = ("--seats", "V1,V2")
    #: The verification the result card offers (``v``): its seats and bars.
    verification: VerifyPlan = field(
        default_factory=lambda: VerifyPlan(CaptureSettings(seats=("V1", "V2"), poses_per_seat=10))
    )

    @property
    def journal_path(self) -> Path:
        return self.plan.path

    @property
    def reidentify(self) -> bool:
        """``--reidentify``: the journal is a finished session, identified again (nothing
        captured)."""
        return self.plan.action == "reidentify"

    @property
    def source_name(self) -> str:
        """How the source is described in the journal and on screen (``"can vcan0"``)."""
        return self.source.description

    def open_source(self) -> EncoderSource:
        """Open the encoders; raises ``DriverError``."""
        return self.source.open()


def new_acquisition(session: Session, progress: ProgressCallback) -> Acquisition:
    """The capture of ``session`` (:class:`armcal.api.Acquisition`, as ``armcal acquire`` runs
    it: the operators' instructions, the events, the guidance and the encoder serials), resuming
    its journal when there is one; ``progress`` gets the runner's snapshots.

    :raises DataFileError: the journal exists but is not a valid journal.
    :raises ConfigError: it belongs to another arm or names other seats.
    """
    return Acquisition(
        session.source,
        session.profile,
        session.capture,
        session.plan,
        display_params=session.display_params,
        guidance=GuidanceSettings(target_um=session.target_um, lengths=session.lengths),
        job=JobContext(listeners=(progress,)),
    )


@dataclass(frozen=True)
class LiveReading:
    """What the live view shows after a read: the sample (None when the read failed), the
    fault that made it fail, and every fault counted so far by kind."""

    sample: Sample | None
    fault: FaultEvent | None
    fault_counts: dict[str, int]


def read_live(
    open_source: Callable[[], EncoderSource],
    deliver: Callable[[LiveReading], object],
    stop: threading.Event,
    *,
    answer_timeout_s: float | None = None,
    refresh_s: float = 0.1,
    read_timeout_s: float = 0.5,
    reopen_after_s: float = 3.0,
    reopen_interval_s: float = 1.0,
) -> None:
    """The live view's loop: read through a :class:`~armcal.acquisition.reader.ReopeningReader`
    and hand a reading to ``deliver`` at most every ``refresh_s`` (at once when it carries
    faults), until ``stop`` is set; always closes the source it opened. Fault counts are the
    reader's incidents, one per fault across reopens.

    :raises NoAnswerError: with ``answer_timeout_s``, no sample in that time from the start.
    """
    reader = ReopeningReader(
        open_source,
        read_timeout_s=read_timeout_s,
        reopen_after_s=reopen_after_s,
        reopen_interval_s=reopen_interval_s,
        answer_timeout_s=answer_timeout_s,
        stop=stop,
    )
    next_s = 0.0
    with reader:
        while not stop.is_set():
            reading = reader.read()
            if reading.sample is None:
                deliver(LiveReading(None, reading.fault, reading.fault_counts))
            elif reading.faults or time.monotonic() >= next_s:
                next_s = time.monotonic() + refresh_s
                deliver(LiveReading(reading.sample, None, reading.fault_counts))


class EncoderOwner:
    """Lets one worker at a time hold the encoders: a screen's worker waits here while the
    previous screen's worker closes its source (two sources on one bus would both send SYNC)."""

    #: How often a waiting worker looks at its cancellation (s).
    POLL_S = 0.05

    def __init__(self) -> None:
        self._lock = threading.Lock()

    @contextlib.contextmanager
    def hold(self, cancelled: threading.Event) -> Iterator[bool]:
        """Yields True once the encoders are this worker's, False if cancelled first."""
        while not self._lock.acquire(timeout=self.POLL_S):
            if cancelled.is_set():
                yield False
                return
        try:
            yield True
        finally:
            self._lock.release()
