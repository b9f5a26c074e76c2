"""The capture state machine: which samples become calibration poses, and what to tell the operator.

Pure logic, fed one :class:`drivers.Sample` at a time (no I/O, no clock of its own: time is the
samples' ``timestamp_s``), so it is tested with synthetic samples and reused by the headless
runner and the TUI alike.

A pose is captured when the arm has been **still** for ``hold_s``: every joint's readings stayed
within ``still_tol_deg`` peak to peak, no sample in that window carried a fault event or a
non-OK status, no serial poll took longer than ``max_poll_s`` (its six joints were read too far
apart to vouch for each other), and no gap between samples exceeded ``max_gap_s``. Anything else
restarts the window. The pose captured is the window's mean reading. It must be **distinct**: its
joint-space distance (Euclidean norm of the six wrapped differences, degrees) to every pose
already captured in that seat must exceed ``min_separation_deg``, or it is rejected as a
duplicate. Once a seat has a few poses, a pose whose tip lies far outside the seat's spread is
rejected as an outlier and the operator asked to re-seat (:mod:`armcal.acquisition.tip_spread`).
After a capture or a rejection the arm must move that far away before the next window can arm.

Seats: the operator says when the probe is in the next seat (:meth:`CaptureMachine.confirm_seat`,
:meth:`CaptureMachine.select_seat`), and with ``auto_seat`` the machine recognises it too: the
tip computed with the nominal parameters of a still pose more than ``seat_radius_mm`` from the
current seat's mean tip belongs to another seat (a known one when it is near that seat's mean,
else the next seat not yet started). Seats are hundreds of mm apart, nominal errors a few mm.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from armcal.acquisition.tip_spread import off_spread
from armcal.base.errors import ConfigError
from armcal.calib.kinematics import tip_points
from armcal.calib.metrics import seat_statistics
from armcal.calib.posedata import PoseData
from armcal.drivers.base import FaultEvent, Sample, wrap_deg

#: A fault of the same kind on the same joint within this many seconds is not shown again.
FAULT_REPEAT_S = 2.0
#: The capture pace (poses per minute, time left) is taken over the seat's latest poses.
PACE_POSES = 10
#: A seat's live spread check is turned off (and the operator told why) once it has rejected
#: more than ``OUTLIER_SLACK + OUTLIER_SHARE * poses captured in the seat``: a check that rejects
#: good poses over and over would stall the capture; the identification screens every pose.
OUTLIER_SLACK = 2
OUTLIER_SHARE = 0.1
#: No pose captured for this long (s, the samples' clock) while the arm should be giving poses
#: is said, with what stood in the way, and again after as long.
STALL_S = 60.0
#: Gaps between samples seen before their rate is compared with ``max_gap_s``.
RATE_SAMPLES = 20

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


class EventKind(enum.Enum):
    PROMPT = "prompt"
    HOLD_STILL = "hold_still"
    CAPTURED = "captured"
    DUPLICATE = "duplicate"
    OUTLIER = "outlier"
    OFF_SEAT = "off_seat"
    SEAT_FULL = "seat_full"
    SEAT_CHANGED = "seat_changed"
    UNDONE = "undone"
    FAULT = "fault"
    #: The predicted accuracy of the poses so far (a guided capture,
    #: ``armcal.acquisition.guidance``).
    PREDICTION = "prediction"
    #: No pose for :data:`STALL_S`: what stood in the way, and what to do.
    STALLED = "stalled"
    DONE = "done"


@dataclass(frozen=True)
class Stillness:
    """How still a captured window was."""

    window_s: float
    samples: int
    #: Peak-to-peak of each joint's readings over the window (deg).
    span_deg: tuple[float, ...]
    #: Longest serial poll in the window (s); None for CAN samples.
    max_poll_s: float | None


@dataclass(frozen=True)
class CapturedPose:
    """One pose: the window's mean readings (deg) in a seat, at the window's last sample."""

    seat: str
    timestamp_s: float
    readings_deg: tuple[float, ...]
    stillness: Stillness


@dataclass(frozen=True)
class Rejection:
    """A still pose refused: ``kind`` "duplicate" of pose ``nearest`` (an index into the poses),
    ``distance_deg`` away, or "outlier" (its tip outside the seat's spread; ``reason`` says)."""

    seat: str
    timestamp_s: float
    readings_deg: tuple[float, ...]
    distance_deg: float | None
    nearest: int | None
    kind: str = "duplicate"
    reason: str = ""


@dataclass(frozen=True)
class CaptureEvent:
    """Something the operator should see; ``pose``/``rejection``/``undone`` (a pose taken back)
    ride along for the journal, ``fault`` for a headless client (``armcal --events json``)."""

    kind: EventKind
    message: str
    timestamp_s: float
    seat: str | None = None
    pose: CapturedPose | None = None
    rejection: Rejection | None = None
    undone: CapturedPose | None = None
    #: What the operator is asked to do, for an operator that reads it (the simulated one):
    #: ``{"op": "seat", "seat": "B"}``, ``{"op": "swing", "joint": 4, "range_deg": 180}``.
    instruction: Mapping[str, object] | None = None
    fault: FaultEvent | None = None
    #: The figures the message states, by name (a prediction's: ``worst_point_um``, ...).
    figures: Mapping[str, object] | None = None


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


def joint_distance_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Joint-space distance (deg): norm of the wrapped differences; ``b`` may be (N, 6)."""
    return np.linalg.norm(wrap_deg(np.asarray(a) - np.asarray(b)), axis=-1)


@dataclass
class _Window:
    """Samples since the arm came to rest: running min, max and sum, so each sample is O(1)."""

    start_s: float
    last_s: float
    low: np.ndarray
    high: np.ndarray
    total: np.ndarray
    samples: int = 1
    max_poll_s: float | None = None

    @classmethod
    def of(cls, t_s: float, angles: np.ndarray, poll_s: float | None) -> _Window:
        return cls(t_s, t_s, angles.copy(), angles.copy(), angles.copy(), 1, poll_s)

    def add(self, t_s: float, angles: np.ndarray, poll_s: float | None, tol_deg: float) -> bool:
        """Add a sample; False (and unchanged) if it breaks the tolerance."""
        low, high = np.minimum(self.low, angles), np.maximum(self.high, angles)
        if np.any(high - low > tol_deg):
            return False
        self.low, self.high, self.last_s = low, high, t_s
        self.total = self.total + angles
        self.samples += 1
        if poll_s is not None:
            self.max_poll_s = max(self.max_poll_s or 0.0, poll_s)
        return True

    @property
    def duration_s(self) -> float:
        return self.last_s - self.start_s


def compile_kernels(params: np.ndarray) -> None:
    """Run the capture's tip and per-seat F kernels once on made-up poses with ``params`` (27,),
    before any encoder is read or a simulator's clock starts: numba compiles a kernel on its
    first call (about 2 s with a cold cache, longer on a slow or loaded CPU), and encoders read
    meanwhile pile up a backlog of samples behind the live ones."""
    made_up = PoseData(np.zeros((2, 6)), np.array(["warm-up"] * 2))
    tip_points(params, made_up.readings_deg[:1])
    seat_statistics(params, made_up)


class CaptureMachine:
    """Decides, sample by sample, what is captured in which seat, and says so in events.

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
        self.poses: list[CapturedPose] = []
        self.duplicates = duplicates
        self.faults = 0
        self._tips: dict[str, list[np.ndarray]] = {s: [] for s in settings.seats}
        self._seat_f: dict[str, float | None] = dict.fromkeys(settings.seats)
        for pose in poses:
            if pose.seat not in self._tips:
                raise ConfigError(f"a pose in seat {pose.seat!r}, not one of {settings.seats}")
            self._add(pose)
        self.seat = next((s for s in settings.seats if not self._full(s)), settings.seats[-1])
        self.state = CaptureState.DONE if self._all_full() else self._seated_state()
        self._window: _Window | None = None
        self._away_from: np.ndarray | None = None
        self._last_angles: np.ndarray | None = None
        self._last_sample_s: float | None = None
        self._last_fault_s: dict[tuple[str, int | None], float] = {}
        #: Outlier rejections of this run in each seat, and the seats whose check is off.
        self._outliers: dict[str, int] = dict.fromkeys(settings.seats, 0)
        self._spread_off: set[str] = set()
        #: Since the latest capture (or the start): when, and what was seen instead.
        self._progress_s: float | None = None
        self._hindrances: collections.Counter[str] = collections.Counter()
        self._gaps_s: collections.deque[float] = collections.deque(maxlen=50)
        self._rate_warned = False
        self._resumed = len(self.poses)
        #: See :attr:`Progress.probe_seat`.
        self.probe_seat: str | None = None

    # --- operator commands ------------------------------------------------------------------

    def begin(self, timestamp_s: float) -> list[CaptureEvent]:
        """The first prompt of a run (a resumed run says what it continues)."""
        if self.state is CaptureState.DONE:
            return [self._event(EventKind.DONE, "all seats have their poses", timestamp_s)]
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
        self._window = None
        self.probe_seat = self.seat
        return [self._event(EventKind.PROMPT, self._shake_text(), timestamp_s)]

    def select_seat(
        self, seat: str, timestamp_s: float, *, seated: bool = True
    ) -> list[CaptureEvent]:
        """The operator says the probe is now in ``seat``; with ``seated=False`` it is on its
        way there: nothing is recorded until :meth:`confirm_seat` (a key pressed before the
        probe moves must not store the old seat's poses under the new name)."""
        if seat not in self._tips:
            raise ConfigError(f"no seat {seat!r}; seats: {', '.join(self.settings.seats)}")
        if self.state is CaptureState.DONE:
            return []
        self.seat = seat
        self._window = self._away_from = None
        if not seated:
            self.state = CaptureState.WAIT_SEAT
            return [self._prompt(timestamp_s)]
        self.state = CaptureState.MOVING
        self.probe_seat = seat
        return [
            self._event(EventKind.SEAT_CHANGED, f"seat {seat}: {self._shake_text()}", timestamp_s)
        ]

    def next_seat(self, timestamp_s: float, *, seated: bool = True) -> list[CaptureEvent]:
        """The operator moves on to the next seat that still needs poses."""
        order = self.settings.seats
        start = order.index(self.seat)
        for seat in order[start + 1 :] + order[: start + 1]:
            if not self._full(seat):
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
        pose = self.poses.pop()
        self._tips[pose.seat].pop()  # the seat's latest tip is this pose's
        self._update_seat_f(pose.seat)
        moved = self.seat != pose.seat or self.state in (CaptureState.DONE, CaptureState.WAIT_SEAT)
        self.seat = pose.seat
        self._window = None
        if moved and not self.settings.auto_seat:
            self.state, self._away_from = CaptureState.WAIT_SEAT, None
        else:
            self.state, self._away_from = CaptureState.MOVE_AWAY, np.array(pose.readings_deg)
        n = len(self._tips[pose.seat])
        text = f"pose undone: seat {pose.seat} back to {n}/{self.settings.poses_per_seat}"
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
            self._gaps_s.append(t - self._last_sample_s)
        self._last_angles, self._last_sample_s = angles, t
        if self.state in (CaptureState.DONE, CaptureState.WAIT_SEAT):
            self._progress_s = None  # waiting for the operator's word is not a stall
            return []
        if self._progress_s is None:
            self._progress_s = t
        return self._rate_warning(t) + self._stalled(t) + self._judge_sample(sample, t, angles)

    def _judge_sample(self, sample: Sample, t: float, angles: np.ndarray) -> list[CaptureEvent]:
        poll_s = None
        if sample.poll_start_s is not None and sample.poll_end_s is not None:
            poll_s = sample.poll_end_s - sample.poll_start_s
        untrusted = bool(sample.events) or any(sample.status)  # OK is the empty flag
        if untrusted or (poll_s is not None and poll_s > self.settings.max_poll_s):
            self._restart(None)
            return []
        if self.state is CaptureState.MOVE_AWAY:
            assert self._away_from is not None
            if joint_distance_deg(angles, self._away_from) <= self.settings.min_separation_deg:
                return []
            self.state = CaptureState.MOVING
        return self._track(t, angles, poll_s)

    def fault(self, event: FaultEvent) -> list[CaptureEvent]:
        """A fault (raised by a read or delivered in a sample): the window restarts; shown
        unless the same kind on the same joint was shown within :data:`FAULT_REPEAT_S`."""
        self.faults += 1
        self._hindrances["fault"] += 1
        self._restart(None)
        key = (event.kind, event.joint)
        last_s = self._last_fault_s.get(key)
        if last_s is not None and abs(event.timestamp_s - last_s) < FAULT_REPEAT_S:
            return []
        self._last_fault_s[key] = event.timestamp_s
        shown = self._event(EventKind.FAULT, f"fault: {event.message}", event.timestamp_s)
        return [dataclasses.replace(shown, fault=event)]

    def bus_back(self, event: FaultEvent) -> list[CaptureEvent]:
        """The end of a "bus lost" incident: shown (not counted again); the window restarts."""
        self._restart(None)
        shown = self._event(EventKind.FAULT, event.message, event.timestamp_s)
        return [dataclasses.replace(shown, fault=event)]

    # --- display ----------------------------------------------------------------------------

    def progress(self) -> Progress:
        """Counts and the live single-point error of the latest sample."""
        live = None
        tips = self._tips[self.seat]
        if self._last_angles is not None and tips:
            tip = tip_points(self.display_params, self._last_angles[None])[0, 0]
            live = float(np.linalg.norm(tip - self._mean_tip(self.seat, self.display_params)))
        times_s = [p.timestamp_s for p in self.poses if p.seat == self.seat][-PACE_POSES:]
        per_min = left_s = None
        if len(times_s) >= 2 and times_s[-1] > times_s[0]:
            per_s = (len(times_s) - 1) / (times_s[-1] - times_s[0])
            per_min = 60.0 * per_s
            left_s = max(self.settings.poses_per_seat - len(self._tips[self.seat]), 0) / per_s
        return Progress(
            state=self.state,
            seat=self.seat,
            counts=self.counts(),
            poses_per_seat=self.settings.poses_per_seat,
            duplicates=self.duplicates,
            faults=self.faults,
            angles_deg=None if self._last_angles is None else tuple(self._last_angles.tolist()),
            live_error_mm=live,
            seat_f_mm=self._seat_f[self.seat],
            sample_s=self._last_sample_s,
            poses_per_min=per_min,
            time_left_s=left_s,
            probe_seat=self.probe_seat,
        )

    def counts(self) -> dict[str, int]:
        return {seat: len(tips) for seat, tips in self._tips.items()}

    # --- internals --------------------------------------------------------------------------

    def _track(self, t: float, angles: np.ndarray, poll_s: float | None) -> list[CaptureEvent]:
        window = self._window
        gap = window is not None and not 0 <= t - window.last_s <= self.settings.max_gap_s
        if window is None or gap or not window.add(t, angles, poll_s, self.settings.still_tol_deg):
            self._restart(_Window.of(t, angles, poll_s))
            return []
        if window.duration_s >= self.settings.hold_s:
            return self._judge(window)
        if self.state is CaptureState.MOVING:
            self.state = CaptureState.HOLDING
            return [self._event(EventKind.HOLD_STILL, "hold still", t)]
        return []

    def _restart(self, window: _Window | None) -> None:
        self._window = window
        if self.state is CaptureState.HOLDING:
            self.state = CaptureState.MOVING

    def _judge(self, window: _Window) -> list[CaptureEvent]:
        """A still window: capture it, or say why not; either way the arm must move away."""
        t = window.last_s
        reading = window.total / window.samples
        self._window = None
        self._away_from = reading
        self.state = CaptureState.MOVE_AWAY
        tip = tip_points(self.nominal, reading[None])[0, 0]
        events: list[CaptureEvent] = []
        seat, why = self._seat_of(tip)
        self.probe_seat = seat
        if seat is None:
            self._hindrances["off_seat"] += 1
            return [self._event(EventKind.OFF_SEAT, f"off seat: {why}; pose ignored", t)]
        if self._full(seat):
            self._hindrances["seat_full"] += 1
            text = f"the probe is in seat {seat}, which is full: {self._next_text()}"
            return [self._event(EventKind.SEAT_FULL, text, t)]
        if seat != self.seat:
            self.seat = seat
            events.append(
                self._event(EventKind.SEAT_CHANGED, f"probe recognised in seat {seat}", t)
            )
        readings = tuple(float(v) for v in reading)
        duplicate = self._nearest(seat, reading)
        if duplicate is not None:
            index, distance = duplicate
            self.duplicates += 1
            self._hindrances["duplicate"] += 1
            rejection = Rejection(seat, t, readings, distance, index)
            text = (
                f"duplicate rejected: {distance:.1f} deg from pose {index + 1} "
                f"(need > {self.settings.min_separation_deg:g} deg); move the joints further"
            )
            return [*events, self._event(EventKind.DUPLICATE, text, t, rejection=rejection)]
        outlying = None
        if seat not in self._spread_off:
            calibrated = self.display_params is not self.nominal
            outlying = off_spread(
                self.display_params, self._seat_readings(seat), reading, calibrated=calibrated
            )
        if outlying is not None and self._outliers[seat] + 1 > self._outlier_budget(seat):
            events.append(self._spread_check_off(seat, outlying, t))
        elif outlying is not None:
            self._outliers[seat] += 1
            self._hindrances["outlier"] += 1
            rejection = Rejection(seat, t, readings, None, None, "outlier", outlying)
            text = f"re-seat the probe in {seat}, then move to the next pose"
            return [
                *events,
                self._event(EventKind.OUTLIER, f"rejected: {outlying}", t, rejection=rejection),
                self._event(EventKind.PROMPT, text, t),
            ]
        span = tuple(float(v) for v in window.high - window.low)
        pose = CapturedPose(
            seat, t, readings, Stillness(window.duration_s, window.samples, span, window.max_poll_s)
        )
        self._add(pose)
        self._progress_s, self._hindrances = t, collections.Counter()
        n, total = len(self._tips[seat]), self.settings.poses_per_seat
        text = f"captured {n}/{total} in seat {seat}"
        if self.settings.max_poses is not None:
            least = n if n > total else f"{n}/{total}"
            text = f"captured {least} in seat {seat} ({len(self.poses)} of at most "
            text += f"{self.settings.max_poses} in all)"
        if self._seat_f[seat] is not None:
            text += f"; seat F {self._seat_f[seat]:.3f} mm"
        events.append(self._event(EventKind.CAPTURED, text, t, pose=pose))
        if self._full(seat):
            events += self._seat_done(t)
        elif self._beyond_least() and len(self.poses) == self._least_poses():
            text = f"every seat has its {total} poses; capturing on towards the target"
            events.append(self._event(EventKind.PROMPT, text, t))
        return events

    def _outlier_budget(self, seat: str) -> float:
        return OUTLIER_SLACK + OUTLIER_SHARE * len(self._tips[seat])

    def _spread_check_off(self, seat: str, why: str, t: float) -> CaptureEvent:
        """The seat has rejected more poses than a seated probe would give: the check, not the
        poses, is likely wrong (the nominal arm far off in these configurations)."""
        self._spread_off.add(seat)
        text = (
            f"{self._outliers[seat] + 1} poses in seat {seat} lay outside its spread "
            f"(the latest: {why}); that many means the nominal arm is off in these "
            f"configurations rather than the probe: the spread check is off for seat {seat} "
            "and the fit screens its poses. If the probe is loose in the cone, re-seat it and "
            "undo the poses taken since"
        )
        return self._event(EventKind.PROMPT, text, t)

    def _stalled(self, t: float) -> list[CaptureEvent]:
        """A STALLED event once no pose has come for :data:`STALL_S`, saying what was seen."""
        assert self._progress_s is not None
        waited_s = t - self._progress_s
        if waited_s < STALL_S:
            return []
        seen = self._hindrances
        self._progress_s, self._hindrances = t, collections.Counter()
        names = {"off_seat": "off-seat pose", "seat_full": "full-seat pose"}
        what = ", ".join(
            f"{n} {names.get(kind, kind)}{'' if n == 1 else 's'}"
            for kind, n in seen.most_common()
        )
        advice = {
            "duplicate": "move the joints further between poses (--min-separation-deg "
            f"{self.settings.min_separation_deg:g})",
            "off_seat": f"seat the probe in {self.seat} (a tip farther than --seat-radius-mm "
            f"{self.settings.seat_radius_mm:g} from a seat's mean is off seat)",
            "seat_full": f"{self._next_text()}",
            "outlier": f"re-seat the probe in {self.seat}",
            "fault": "see the faults above: the encoders are not giving clean samples",
        }
        if not seen and self.state is CaptureState.MOVE_AWAY:
            what = (
                f"the arm stayed within {self.settings.min_separation_deg:g} deg of the latest pose"
            )
            todo = "move on to the next pose"
        elif seen:
            todo = advice[seen.most_common(1)[0][0]]
        else:
            what, todo = "no still window", self._no_still_window_advice()
        text = f"no pose captured for {waited_s:.0f} s in seat {self.seat} ({what}): {todo}"
        return [self._event(EventKind.STALLED, text, t)]

    def _rate_warning(self, t: float) -> list[CaptureEvent]:
        """Once, as soon as the samples' rate is known: a ``max_gap_s`` they cannot meet."""
        if self._rate_warned or len(self._gaps_s) < RATE_SAMPLES:
            return []
        self._rate_warned = True
        gap_s = float(np.median(self._gaps_s))
        if gap_s <= self.settings.max_gap_s:
            return []
        return [self._event(EventKind.STALLED, self._no_still_window_advice(), t)]

    def _no_still_window_advice(self) -> str:
        """Why no window was still long enough: the sample rate against the settings, or the
        arm."""
        settings = self.settings
        if self._gaps_s:
            gap_s = float(np.median(self._gaps_s))
            if gap_s > settings.max_gap_s:
                return (
                    f"samples come every {gap_s:.3g} s, more than --max-gap-s "
                    f"{settings.max_gap_s:g}: no window can be still; raise --max-gap-s"
                )
        return (
            f"hold the arm still for {settings.hold_s:g} s (--hold-s), every joint within "
            f"{settings.still_tol_deg:g} deg (--still-tol-deg)"
        )

    def _seat_done(self, t: float) -> list[CaptureEvent]:
        if self._all_full():
            self.state = CaptureState.DONE
            text = "all seats have their poses"
            if self.settings.max_poses is not None:
                text = f"{self.settings.max_poses} poses captured: the most allowed (max_poses)"
            return [self._event(EventKind.DONE, text, t)]
        self.seat = next(s for s in self.settings.seats if not self._full(s))
        if not self.settings.auto_seat:
            self.state = CaptureState.WAIT_SEAT
        return [self._prompt(t)]

    def _seat_of(self, tip: np.ndarray) -> tuple[str | None, str]:
        """The seat this still pose's nominal tip belongs to, or None and why not."""
        radius = self.settings.seat_radius_mm
        if self._tip_distance_mm(self.seat, tip) <= radius:
            return self.seat, ""
        near = [s for s in self._tips if s != self.seat and self._tip_distance_mm(s, tip) <= radius]
        if near and self.settings.auto_seat:
            return near[0], ""
        if near:
            return None, f"the tip is in seat {near[0]}, not {self.seat}"
        if not self._tips[self.seat]:
            return self.seat, ""
        far = self._tip_distance_mm(self.seat, tip)
        if self.settings.auto_seat:
            fresh = next((s for s in self.settings.seats if not self._tips[s]), None)
            if fresh is not None:
                return fresh, ""
        return None, f"the tip is {far:.1f} mm from seat {self.seat}'s mean"

    def _nearest(self, seat: str, reading: np.ndarray) -> tuple[int, float] | None:
        """(index, distance) of the closest pose in ``seat`` if it is a duplicate's."""
        indices = [i for i, p in enumerate(self.poses) if p.seat == seat]
        if not indices:
            return None
        others = np.array([self.poses[i].readings_deg for i in indices])
        distances = joint_distance_deg(reading, others)
        k = int(np.argmin(distances))
        if distances[k] > self.settings.min_separation_deg:
            return None
        return indices[k], float(distances[k])

    def _add(self, pose: CapturedPose) -> None:
        self.poses.append(pose)
        self._tips[pose.seat].append(
            tip_points(self.nominal, np.array(pose.readings_deg)[None])[0, 0]
        )
        self._update_seat_f(pose.seat)

    def _update_seat_f(self, seat: str) -> None:
        seat_poses = [p.readings_deg for p in self.poses if p.seat == seat]
        self._seat_f[seat] = None
        if len(seat_poses) >= 2:
            data = PoseData(np.array(seat_poses), np.array([seat] * len(seat_poses)))
            self._seat_f[seat] = seat_statistics(self.display_params, data)[0].objective_mm

    def _seat_readings(self, seat: str) -> np.ndarray:
        return np.array([p.readings_deg for p in self.poses if p.seat == seat]).reshape(-1, 6)

    def _mean_tip(self, seat: str, params: np.ndarray) -> np.ndarray:
        if params is self.nominal:
            return np.mean(self._tips[seat], axis=0)
        return tip_points(params, self._seat_readings(seat))[0].mean(axis=0)

    def _tip_distance_mm(self, seat: str, tip: np.ndarray) -> float:
        if not self._tips[seat]:
            return math.inf
        return float(np.linalg.norm(tip - self._mean_tip(seat, self.nominal)))

    def _full(self, seat: str) -> bool:
        """A seat takes no more poses: it has its ``poses_per_seat`` (while any seat lacks its
        own, with ``max_poses``), or ``max_poses`` are captured in all."""
        ceiling = self.settings.max_poses
        if ceiling is not None and len(self.poses) >= ceiling:
            return True
        if self._beyond_least():
            return False
        return len(self._tips[seat]) >= self.settings.poses_per_seat

    def _beyond_least(self) -> bool:
        """With ``max_poses``, every seat has its ``poses_per_seat``: poses go anywhere."""
        return self.settings.max_poses is not None and all(
            len(tips) >= self.settings.poses_per_seat for tips in self._tips.values()
        )

    def _least_poses(self) -> int:
        return len(self.settings.seats) * self.settings.poses_per_seat

    def _all_full(self) -> bool:
        return all(self._full(s) for s in self.settings.seats)

    def _seated_state(self) -> CaptureState:
        return CaptureState.MOVING if self.settings.auto_seat else CaptureState.WAIT_SEAT

    def _shake_text(self) -> str:
        return "move the joints through their range, holding still now and then"

    def _next_text(self) -> str:
        pending = [s for s in self.settings.seats if not self._full(s)]
        return f"seat the probe in {pending[0]}" if pending else "all seats have their poses"

    def _prompt(self, t: float) -> CaptureEvent:
        n = len(self._tips[self.seat])
        have = f" ({n}/{self.settings.poses_per_seat} captured)" if n else ""
        if self.state is CaptureState.WAIT_SEAT:
            text = f"seat the probe in {self.seat}{have}, then confirm"
        else:
            text = f"seat the probe in {self.seat}{have} and {self._shake_text()}"
        event = self._event(EventKind.PROMPT, text, t)
        return replace(event, instruction={"op": "seat", "seat": self.seat})

    def _event(
        self,
        kind: EventKind,
        message: str,
        timestamp_s: float,
        *,
        pose: CapturedPose | None = None,
        rejection: Rejection | None = None,
    ) -> CaptureEvent:
        return CaptureEvent(kind, message, timestamp_s, self.seat, pose, rejection)
