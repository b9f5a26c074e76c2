"""The capture state machine: which samples become calibration poses, and what to tell the operator.

Pure logic, fed one :class:`drivers.Sample` at a time (no I/O, no clock of its own: time is the
samples' ``timestamp_s``), so it is tested with synthetic samples and reused by the headless
runner and the TUI alike. :class:`CaptureMachine` holds the state; the rules are its
collaborators' (a still window is judged by :mod:`armcal.acquisition.judging`; the events and
the poses and refusals they carry are :mod:`armcal.acquisition.capture_events`'):

- a pose is captured when the arm has been **still** for ``hold_s``
  (:mod:`armcal.acquisition.stillness`: every joint within ``still_tol_deg`` peak to peak, no
  fault event, no non-OK status, no serial poll over ``max_poll_s``, no gap over ``max_gap_s``).
  The pose is the window's mean reading;
- it must be **distinct**: farther than ``min_separation_deg`` in joint space (the Euclidean norm
  of the six wrapped differences, degrees) from every pose already captured in its seat, or it
  is a duplicate (:mod:`armcal.acquisition.seatbook`);
- once a seat has a few poses, a pose whose tip lies far outside the seat's spread is rejected
  as an outlier and the operator asked to re-seat (:mod:`armcal.acquisition.tip_spread`);
- after a capture or a rejection the arm must move that far away before the next window arms;
- no pose for a minute is said, with what stood in the way (:mod:`armcal.acquisition.stall`);
- the operator's words are :mod:`armcal.acquisition.prompts`'.

Seats: the operator says when the probe is in the next seat (:meth:`CaptureMachine.confirm_seat`,
:meth:`CaptureMachine.select_seat`), and with ``auto_seat`` the machine recognises it too: the
tip computed with the nominal parameters of a still pose more than ``seat_radius_mm`` from the
current seat's mean tip belongs to another seat (a known one when it is near that seat's mean,
else the next seat not yet started). Seats are hundreds of mm apart, nominal errors a few mm.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from armcal.acquisition import prompts
from armcal.acquisition.capture_events import CapturedPose, CaptureEvent, EventKind
from armcal.acquisition.judging import WindowJudge
from armcal.acquisition.seatbook import SeatBook, joint_distance_deg
from armcal.acquisition.stall import StallWatch
from armcal.acquisition.stillness import Hold, StillnessDetector, StillWindow
from armcal.base.errors import ConfigError
from armcal.drivers.base import FaultEvent, Sample

#: A fault of the same kind on the same joint within this many seconds is not shown again.
FAULT_REPEAT_S = 2.0
#: The capture pace (poses per minute, time left) is taken over the seat's latest poses.
PACE_POSES = 10

#: Most poses a seat may ask for.
MAX_POSES_PER_SEAT = 10_000
#: ``(low, high]`` of each number setting: beyond, a capture never ends (``hold_s = inf``,
#: ``min_separation_deg = 400``) or captures a moving arm (``still_tol_deg = 1e9``).
SETTING_RANGES: dict[str, tuple[float, float]] = {
    "still_tol_deg": (0.0, 0.5),
    "hold_s": (0.0, 30.0),
    "min_separation_deg": (0.0, 180.0),
    "max_poll_s": (0.0, 5.0),
    "max_gap_s": (0.0, 5.0),
    "seat_radius_mm": (10.0, 2000.0),
}
#: Why a range is what it is, where the number alone does not say.
SETTING_REASONS = {
    "seat_radius_mm": "the nominal arm's tips of one seat lie up to about 6 mm from their mean "
    "(simulated Table 1 arm): a smaller radius files a seat's poses under another and the "
    "capture stalls; seats are hundreds of mm apart, so the default 25 loses nothing",
}


@dataclass(frozen=True)
class CaptureSettings:
    """What makes a pose worth capturing, and how many; units in the names."""

    seats: tuple[str, ...] = ("A",)
    #: Poses per seat; with ``max_poses`` the least, capture going on beyond it until
    #: :meth:`CaptureMachine.finish` (a guide's target reached) or ``max_poses`` in all.
    poses_per_seat: int = 60
    max_poses: int | None = None
    #: Peak-to-peak limit of every joint's readings over the stillness window.
    still_tol_deg: float = 0.002
    #: How long the arm must stay still before a pose is captured.
    hold_s: float = 0.25
    #: Least joint-space distance between two poses of one seat; closer is a duplicate.
    min_separation_deg: float = 5.0
    #: Longest serial poll (first request to last answer) a still window may contain.
    max_poll_s: float = 0.05
    #: Longest gap between two samples inside a still window.
    max_gap_s: float = 0.1
    #: Recognise the seat from the nominal tip as well as from the operator's word.
    auto_seat: bool = False
    #: A still pose whose nominal tip is farther than this from the seat's mean is elsewhere.
    seat_radius_mm: float = 25.0

    def __post_init__(self) -> None:
        if not self.seats or len(set(self.seats)) != len(self.seats):
            raise ConfigError(f"seats must be distinct names, got {list(self.seats)}")
        if any(not isinstance(s, str) or not s.replace("_", "").isalnum() for s in self.seats):
            raise ConfigError(f"seat names are letters, digits and _, got {list(self.seats)}")
        if isinstance(self.poses_per_seat, bool) or not (
            isinstance(self.poses_per_seat, int) and 1 <= self.poses_per_seat <= MAX_POSES_PER_SEAT
        ):
            raise ConfigError(
                f"poses_per_seat must be an integer in 1..{MAX_POSES_PER_SEAT}: "
                f"{repr(self.poses_per_seat)[:40]}"
            )
        least = len(self.seats) * self.poses_per_seat
        if self.max_poses is not None and (
            isinstance(self.max_poses, bool)
            or not isinstance(self.max_poses, int)
            or self.max_poses < least
        ):
            raise ConfigError(
                f"max_poses must be an integer of at least {len(self.seats)} seats x "
                f"{self.poses_per_seat} poses = {least}, got {self.max_poses!r}"
            )
        for f in fields(self):
            value = getattr(self, f.name)
            low, high = SETTING_RANGES.get(f.name, (0.0, math.inf))
            number = isinstance(value, int | float) and not isinstance(value, bool)
            # compared as they are: math.isfinite of a 401-digit integer raises OverflowError
            if f.type == "float" and not (number and low < value <= high and value == value):
                shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:20]}..."
                reason = f" ({SETTING_REASONS[f.name]})" if f.name in SETTING_REASONS else ""
                raise ConfigError(
                    f"{f.name} must be a number in ({low:g}, {high:g}]: {shown}{reason}"
                )

    def to_dict(self) -> dict:
        return asdict(self) | {"seats": list(self.seats)}

    @classmethod
    def from_dict(cls, doc: Mapping) -> CaptureSettings:
        """Settings from :meth:`to_dict` output; unknown keys are refused by name."""
        unknown = set(doc) - {f.name for f in fields(cls)}
        if unknown:
            raise ConfigError(f"unknown capture setting(s): {', '.join(sorted(unknown))}")
        values = dict(doc)
        if "seats" in values:
            values["seats"] = tuple(values["seats"])
        try:
            return cls(**values)
        except TypeError as err:
            raise ConfigError(f"capture settings: {err}") from err


class CaptureState(enum.Enum):
    """Where the operator is in the capture of one seat."""

    #: Waiting for the operator to say the probe is seated in the current seat.
    WAIT_SEAT = "wait_seat"
    #: Probe seated, arm moving: waiting for it to come to rest.
    MOVING = "moving"
    #: At rest, but not yet for ``hold_s``.
    HOLDING = "holding"
    #: A pose was just captured or rejected: the arm must move away before the next.
    MOVE_AWAY = "move_away"
    #: Every seat has its poses.
    DONE = "done"


@dataclass(frozen=True)
class Progress:
    """A snapshot for display: state, counts and the live single-point error (mm)."""

    state: CaptureState
    seat: str
    counts: dict[str, int]
    poses_per_seat: int
    duplicates: int
    faults: int
    angles_deg: tuple[float, ...] | None
    #: Distance of the current pose's tip from the seat's mean captured tip (None: no mean yet).
    live_error_mm: float | None
    #: The seat's F = mean(E) + 3 std(E) over its captured poses (None: fewer than 2).
    seat_f_mm: float | None
    #: Timestamp of the latest sample fed (s, the samples' clock; None: none yet).
    sample_s: float | None = None
    #: The current seat's capture pace over its recent poses (None: fewer than 2 poses).
    poses_per_min: float | None = None
    #: At that pace, how long the current seat's remaining poses take (s).
    time_left_s: float | None = None
    #: Where the probe was last seen: the seat of the latest still pose's tip, or the one the
    #: operator said it is in (None: not known). It differs from ``seat`` between an automatic
    #: seat change and the probe's arrival in the new seat.
    probe_seat: str | None = None


class CaptureMachine:
    """Decides, sample by sample, what is captured in which seat, and says so in events.

    It holds the state (:class:`CaptureState`) and asks its collaborators the rest: a
    :class:`StillnessDetector` when the arm is still, a :class:`WindowJudge` whether a still
    window's pose is captured or refused (by a :class:`SeatBook`, which files the poses by seat,
    and each seat's tip-spread check), a :class:`StallWatch` whether poses have stopped coming,
    and what to say then; :mod:`prompts` words the events.

    :param settings: capture rules.
    :param nominal: the profile's nominal parameters (27,), for seat recognition.
    :param display_params: parameters of the live single-point error (default ``nominal``).
    :param poses, duplicates: what a journal already holds, to resume from.
    """

    def __init__(
        self,
        settings: CaptureSettings,
        nominal: np.ndarray,
        *,
        display_params: np.ndarray | None = None,
        poses: Sequence[CapturedPose] = (),
        duplicates: int = 0,
    ) -> None:
        self.settings = settings
        self.nominal = np.asarray(nominal, dtype=float)
        self.display_params = self.nominal if display_params is None else display_params
        self.duplicates = duplicates
        self.faults = 0
        self._book = SeatBook(settings, self.nominal)
        for pose in poses:
            self._book.add(pose, self.display_params)
        pending = self._book.pending()
        self.seat = pending[0] if pending else settings.seats[-1]
        self.state = CaptureState.DONE if self._book.all_full() else self._seated_state()
        self._stillness = StillnessDetector(
            still_tol_deg=settings.still_tol_deg,
            hold_s=settings.hold_s,
            max_gap_s=settings.max_gap_s,
            max_poll_s=settings.max_poll_s,
        )
        self._window_judge = WindowJudge(settings, self._book)
        self._stall = StallWatch()
        self._away_from: np.ndarray | None = None
        self._last_angles: np.ndarray | None = None
        self._last_sample_s: float | None = None
        self._last_fault_s: dict[tuple[str, int | None], float] = {}
        self._resumed = len(self.poses)
        #: See :attr:`Progress.probe_seat`.
        self.probe_seat: str | None = None

    def judge_by(self, parameters: np.ndarray) -> None:
        """The live error, seat F and the tip-spread check judge by ``parameters`` from now on
        (the guide's latest fit: um, not the nominal arm's mm)."""
        self.display_params = parameters

    @property
    def poses(self) -> list[CapturedPose]:
        """Every pose captured, in order (a resumed session's first)."""
        return self._book.poses

    # --- operator commands ------------------------------------------------------------------

    def begin(self, timestamp_s: float) -> list[CaptureEvent]:
        """The first prompt of a run (a resumed run says what it continues)."""
        if self.state is CaptureState.DONE:
            return [self._event(EventKind.DONE, prompts.ALL_SEATS_DONE, timestamp_s)]
        prompt = self._prompt(timestamp_s)
        if self._resumed and prompt.instruction is not None:
            # a resumed session: an operator who follows instructions (the simulated one) must
            # not repeat the poses of the runs before
            prompt = replace(prompt, instruction={**prompt.instruction, "resumed": self._resumed})
        return [prompt]

    def confirm_seat(self, timestamp_s: float) -> list[CaptureEvent]:
        """The operator says the probe is seated in the current seat."""
        if self.state is not CaptureState.WAIT_SEAT:
            return []
        self.state = CaptureState.MOVING
        self._stillness.restart()
        self.probe_seat = self.seat
        return [self._event(EventKind.PROMPT, prompts.SHAKE, timestamp_s)]

    def select_seat(
        self, seat: str, timestamp_s: float, *, seated: bool = True
    ) -> list[CaptureEvent]:
        """The operator says the probe is now in ``seat``; with ``seated=False`` it is on its
        way there: nothing is recorded until :meth:`confirm_seat` (a key pressed before the
        probe moves must not store the old seat's poses under the new name)."""
        if seat not in self.settings.seats:
            raise ConfigError(f"no seat {seat!r}; seats: {', '.join(self.settings.seats)}")
        if self.state is CaptureState.DONE:
            return []
        self.seat = seat
        self._stillness.restart()
        self._away_from = None
        if not seated:
            self.state = CaptureState.WAIT_SEAT
            return [self._prompt(timestamp_s)]
        self.state = CaptureState.MOVING
        self.probe_seat = seat
        return [self._event(EventKind.SEAT_CHANGED, prompts.seat_selected(seat), timestamp_s)]

    def next_seat(self, timestamp_s: float, *, seated: bool = True) -> list[CaptureEvent]:
        """The operator moves on to the next seat that still needs poses."""
        order = self.settings.seats
        start = order.index(self.seat)
        for seat in order[start + 1 :] + order[: start + 1]:
            if not self._book.full(seat):
                return self.select_seat(seat, timestamp_s, seated=seated)
        return []

    def undo_last(self, timestamp_s: float) -> list[CaptureEvent]:
        """Take the latest captured pose back (the operator saw the probe lift, say).

        The capture goes on in that pose's seat: if the probe may have left it (the pose
        completed its seat, or another seat was chosen since), it waits for the operator's
        word again without ``auto_seat``; else the arm must move away from the pose first.
        """
        if not self.poses:
            return []
        pose = self._book.pop(self.display_params)
        moved = self.seat != pose.seat or self.state in (CaptureState.DONE, CaptureState.WAIT_SEAT)
        self.seat = pose.seat
        self._stillness.restart()
        if moved and not self.settings.auto_seat:
            self.state, self._away_from = CaptureState.WAIT_SEAT, None
        else:
            self.state, self._away_from = CaptureState.MOVE_AWAY, np.array(pose.readings_deg)
        text = prompts.undone(pose.seat, self._book.count(pose.seat), self.settings.poses_per_seat)
        event = CaptureEvent(EventKind.UNDONE, text, timestamp_s, pose.seat, undone=pose)
        return [event, self._prompt(timestamp_s)] if moved else [event]

    def finish(self, message: str, timestamp_s: float) -> list[CaptureEvent]:
        """End the capture now (a guide's target is reached): the state becomes DONE."""
        if self.state is CaptureState.DONE:
            return []
        self.state = CaptureState.DONE
        return [self._event(EventKind.DONE, message, timestamp_s)]

    # --- samples and faults -----------------------------------------------------------------

    def feed(self, sample: Sample) -> list[CaptureEvent]:
        """Judge one sample; returns what changed, for display and the journal.

        A sample carrying fault events only restarts the window: report the events themselves
        with :meth:`fault` (the runner does, once each, whether raised by a read or delivered).
        """
        t = sample.timestamp_s
        angles = np.asarray(sample.angles_deg, dtype=float)
        if self._last_sample_s is not None and t > self._last_sample_s:
            self._stall.gap(t - self._last_sample_s)
        self._last_angles, self._last_sample_s = angles, t
        if self.state in (CaptureState.DONE, CaptureState.WAIT_SEAT):
            self._stall.pause()
            return []
        self._stall.wait(t)
        moving_away = self.state is CaptureState.MOVE_AWAY
        notices = self._stall.notices(
            t, self.settings, self.seat, self._book, moving_away=moving_away
        )
        return notices + self._judge_sample(sample, angles)

    def _judge_sample(self, sample: Sample, angles: np.ndarray) -> list[CaptureEvent]:
        if self.state is CaptureState.MOVE_AWAY and self._stillness.trusts(sample):
            assert self._away_from is not None
            if joint_distance_deg(angles, self._away_from) <= self.settings.min_separation_deg:
                return []
            self.state = CaptureState.MOVING
        hold = self._stillness.feed(sample)
        if hold is Hold.BROKEN:
            self._unhold()
        elif hold is Hold.HELD:
            return self._judge(self._stillness.take())
        elif self.state is CaptureState.MOVING:
            self.state = CaptureState.HOLDING
            return [self._event(EventKind.HOLD_STILL, prompts.HOLD_STILL, sample.timestamp_s)]
        return []

    def fault(self, event: FaultEvent) -> list[CaptureEvent]:
        """A fault (raised by a read or delivered in a sample): the window restarts; shown
        unless the same kind on the same joint was shown within :data:`FAULT_REPEAT_S`."""
        self.faults += 1
        self._stall.hinder("fault")
        self._stillness.restart()
        self._unhold()
        key = (event.kind, event.joint)
        last_s = self._last_fault_s.get(key)
        if last_s is not None and abs(event.timestamp_s - last_s) < FAULT_REPEAT_S:
            return []
        self._last_fault_s[key] = event.timestamp_s
        text = prompts.fault(event.message)
        return [self._event(EventKind.FAULT, text, event.timestamp_s, fault=event)]

    def bus_back(self, event: FaultEvent) -> list[CaptureEvent]:
        """The end of a "bus lost" incident: shown (not counted again); the window restarts."""
        self._stillness.restart()
        self._unhold()
        return [self._event(EventKind.FAULT, event.message, event.timestamp_s, fault=event)]

    # --- display ----------------------------------------------------------------------------

    def progress(self) -> Progress:
        """Counts and the live single-point error of the latest sample."""
        live = None
        if self._last_angles is not None:
            live = self._book.live_error_mm(self.seat, self._last_angles, self.display_params)
        per_min, left_s = self._book.pace(self.seat, PACE_POSES)
        return Progress(
            state=self.state,
            seat=self.seat,
            counts=self.counts(),
            poses_per_seat=self.settings.poses_per_seat,
            duplicates=self.duplicates,
            faults=self.faults,
            angles_deg=None if self._last_angles is None else tuple(self._last_angles.tolist()),
            live_error_mm=live,
            seat_f_mm=self._book.seat_f_mm(self.seat),
            sample_s=self._last_sample_s,
            poses_per_min=per_min,
            time_left_s=left_s,
            probe_seat=self.probe_seat,
        )

    def counts(self) -> dict[str, int]:
        return self._book.counts()

    # --- a still window judged --------------------------------------------------------------

    def _judge(self, window: StillWindow) -> list[CaptureEvent]:
        """A still window: capture it, or say why not; either way the arm must move away."""
        self._away_from, self.state = window.mean_deg, CaptureState.MOVE_AWAY
        calibrated = self.display_params is not self.nominal
        judged = self._window_judge.judge(
            window, self.seat, self.display_params, calibrated=calibrated
        )
        self.seat, self.probe_seat = judged.seat, judged.probe_seat
        if judged.refused is not None:
            self._stall.hinder(judged.refused)
        if judged.refused == "duplicate":
            self.duplicates += 1
        if judged.pose is None:
            return judged.events
        return judged.events + self._capture(judged.pose)

    def _capture(self, pose: CapturedPose) -> list[CaptureEvent]:
        seat, t = pose.seat, pose.timestamp_s
        self._book.add(pose, self.display_params)
        self._stall.progressed(t)
        in_seat, f_mm = self._book.count(seat), self._book.seat_f_mm(seat)
        text = prompts.captured(seat, in_seat, len(self.poses), self.settings, f_mm)
        events = [self._event(EventKind.CAPTURED, text, t, pose=pose)]
        if self._book.full(seat):
            events += self._seat_done(t)
        elif self._book.beyond_least() and len(self.poses) == self._book.least_poses():
            text = prompts.capturing_on(self.settings.poses_per_seat)
            events.append(self._event(EventKind.PROMPT, text, t))
        return events

    # --- internals --------------------------------------------------------------------------

    def _unhold(self) -> None:
        """Stillness broken: a holding arm is moving again."""
        if self.state is CaptureState.HOLDING:
            self.state = CaptureState.MOVING

    def _seat_done(self, t: float) -> list[CaptureEvent]:
        if self._book.all_full():
            self.state = CaptureState.DONE
            return [self._event(EventKind.DONE, prompts.all_captured(self.settings), t)]
        self.seat = self._book.pending()[0]
        if not self.settings.auto_seat:
            self.state = CaptureState.WAIT_SEAT
        return [self._prompt(t)]

    def _seated_state(self) -> CaptureState:
        return CaptureState.MOVING if self.settings.auto_seat else CaptureState.WAIT_SEAT

    def _prompt(self, t: float) -> CaptureEvent:
        text = prompts.seat_prompt(
            self.seat,
            self._book.count(self.seat),
            self.settings.poses_per_seat,
            confirm=self.state is CaptureState.WAIT_SEAT,
        )
        event = self._event(EventKind.PROMPT, text, t)
        return replace(event, instruction={"op": "seat", "seat": self.seat})

    def _event(
        self,
        kind: EventKind,
        message: str,
        timestamp_s: float,
        *,
        pose: CapturedPose | None = None,
        fault: FaultEvent | None = None,
    ) -> CaptureEvent:
        return CaptureEvent(kind, message, timestamp_s, self.seat, pose, fault=fault)
