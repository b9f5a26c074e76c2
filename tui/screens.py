"""The live and capture screens, each owning one workflow: watch the encoders, capture poses.

Blocking work runs in thread workers that post messages; only the handlers on the app's
thread touch widgets. A screen's encoder worker runs while the screen is shown: switching away
stops it (the capture's journal is saved) and switching back resumes (the journal continues).
Each screen has a banner saying the step and the next action, and a footer with only the keys
that do something now (``check_action``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, cast

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.message import Message
from textual.screen import ModalScreen, Screen
from textual.widgets import Footer, Static
from textual.worker import Worker, WorkerState, get_current_worker

from armcal.acquisition.capture import PACE_POSES, CaptureState, Progress
from armcal.acquisition.capture_events import CapturedPose, CaptureEvent, EventKind
from armcal.acquisition.guidance import (
    DEFAULT_SWING_DEG,
    Update,
    joint_coverage_deg,
    needed_text,
)
from armcal.acquisition.journal import read_journal
from armcal.acquisition.runner import AcquisitionRunner, RunResult
from armcal.api import Acquisition
from armcal.base.errors import ArmcalError, NoAnswerError
from armcal.calib.forecast import PosesNeeded
from armcal.calib.identify import MIN_TRAIN_PER_SEAT
from armcal.calib.kinematics import tip_points
from armcal.drivers.base import FaultEvent
from armcal.tui.banner import capture_banner, live_banner
from armcal.tui.faults import Incidents, incident_lines
from armcal.tui.session import LiveReading, Session, new_acquisition, read_live
from armcal.tui.units import plural
from armcal.tui.widgets import (
    NO_STATUS,
    Banner,
    Coverage,
    FaultPanel,
    GuidedForecast,
    JointAngles,
    Para,
    RecentEvents,
    SeatBars,
    SinglePointError,
    TipPosition,
    plain,
)

if TYPE_CHECKING:
    from armcal.tui.app import ArmcalApp


class FaultLog(ModalScreen[None]):
    """Every fault message kept by the screen that opened it, whole (they wrap), newest last;
    Escape or f closes it."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape", "dismiss", "Close"),
        Binding("f", "dismiss", "Close", show=False),
    ]

    def __init__(self, messages: Sequence[str]) -> None:
        super().__init__()
        self.messages = tuple(messages)

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="fault-log"):
            yield Static(plain(self._text()))
        yield Footer()

    def _text(self) -> str:
        count = f"{plural(len(self.messages), 'fault message')}, newest last"
        return "\n".join([count, "", *self.messages])

    def show(self, messages: Sequence[str]) -> None:
        """The messages now (the screen underneath goes on logging while this is open)."""
        self.messages = tuple(messages)
        self.query_one("#fault-log Static", Static).update(plain(self._text()))
        self.query_one("#fault-log").scroll_end(animate=False)

    def on_mount(self) -> None:
        self.query_one("#fault-log").scroll_end(animate=False)


def resumed_text(session: Session) -> str:
    """What a capture resumes: the session's date, its poses and seats ("" for a new one)."""
    if session.reidentify or not session.journal_path.exists():
        return ""
    try:
        journal = read_journal(session.journal_path)
    except ArmcalError:
        return ""  # the capture says what is wrong with it
    if not journal.poses:
        return ""
    return f"resumed the session of {journal.started_utc}: {journal.summary()}"


def identify_word(session: Session) -> str:
    """``--reidentify``'s instruction: the finished journal's poses are identified again."""
    try:
        poses = len(read_journal(session.journal_path).poses)
    except ArmcalError:
        return "press i to identify the captured poses"
    return f"press i to identify the {plural(poses, 'captured pose')}"


class QuitQuestion(ModalScreen[bool]):
    """Asked once when ``q`` comes mid-capture: y or q stops and quits (the journal kept, exit
    130), n or Escape goes on capturing."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("y", "answer(True)", "Stop and quit"),
        Binding("q", "answer(True)", "Stop and quit", show=False),
        Binding("n", "answer(False)", "Go on"),
        Binding("escape", "answer(False)", "Go on", show=False),
    ]

    def __init__(self, text: str) -> None:
        super().__init__()
        self.text = text

    def compose(self) -> ComposeResult:
        with Vertical(id="question"):
            yield Para(self.text)
        yield Footer()

    def action_answer(self, answer: bool) -> None:
        self.dismiss(answer)


class ArmScreen(Screen[None]):
    """A screen of the armcal app: the session and the encoders' owner come from the app."""

    #: Fault messages kept for the fault log (the journal keeps them all).
    FAULT_LOG = 500
    #: The actions whose offer follows the workflow's progress (:meth:`refresh_keys`).
    STATEFUL: ClassVar[tuple[str, ...]] = ()

    def __init__(self) -> None:
        super().__init__()
        self.fault_log: list[str] = []
        self.incidents = Incidents()
        #: What check_action said of STATEFUL when the footer was last drawn.
        self.offered: tuple[bool | None, ...] = ()

    def refresh_keys(self) -> None:
        """Redraw the footer when the keys on offer change. A redraw rebuilds it: not at each
        progress update (10 a second), which a loaded machine cannot keep up with (the
        screen fell 30 s behind)."""
        offered = tuple(self.check_action(action, ()) for action in self.STATEFUL)
        if offered != self.offered:
            self.offered = offered
            self.refresh_bindings()

    def log_faults(self, messages: Sequence[str]) -> None:
        if messages:
            had = bool(self.fault_log)
            self.fault_log = [*self.fault_log, *messages][-self.FAULT_LOG :]
            if isinstance(self.app.screen, FaultLog):  # open: it follows the faults live
                self.app.screen.show(self.fault_log)
            if not had:
                self.refresh_bindings()

    def action_fault_log(self) -> None:
        self.app.push_screen(FaultLog(self.fault_log))

    @property
    def armcal(self) -> ArmcalApp:
        return cast("ArmcalApp", self.app)

    @property
    def session(self) -> Session:
        return self.armcal.session

    def on_worker_state_changed(self, event: Worker.StateChanged) -> None:
        """A worker that raised is shown, never allowed to end the app; but hardware that
        never answered ends it, with exit status 3 and the message (as every command)."""
        error = event.worker.error
        if event.state is WorkerState.ERROR and isinstance(error, NoAnswerError):
            self.armcal.never_answered(error)
        elif event.state is WorkerState.ERROR and error is not None:
            why = (
                str(error) if isinstance(error, ArmcalError) else f"{type(error).__name__}: {error}"
            )
            self.worker_failed(f"{event.worker.name} failed: {why}")

    def worker_failed(self, text: str) -> None:
        self.say(text, "fail")

    def covered(self) -> bool:
        """A dialog (fault log, question) is over this screen: it stays the one at work."""
        return isinstance(self.app.screen, ModalScreen)

    def say(self, action: str, kind: str, detail: str | None = None) -> None:
        banner = self.query_one(Banner)
        banner.action, banner.kind = action, kind
        if detail is not None:
            banner.detail = detail


class LiveScreen(ArmScreen):
    """Connect and watch: six angles, each encoder's status and the arc each joint has swept
    (is every encoder following?), the tip and the faults on one line, then the fault messages
    once there are some: laid out for 80 columns."""

    BINDINGS: ClassVar[list[BindingType]] = [Binding("f", "fault_log", "Faults")]

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        return bool(self.fault_log) if action == "fault_log" else True

    class Reading(Message):
        def __init__(self, reading: LiveReading) -> None:
            super().__init__()
            self.reading = reading

    def compose(self) -> ComposeResult:
        yield Banner()
        yield Para(f"encoders {self.session.source_name}", id="settings")
        angles = JointAngles()
        angles.set_reactive(JointAngles.swept_deg, (0.0,) * 6)
        yield angles
        with Horizontal(id="status"):
            yield TipPosition()
            yield FaultPanel()
        yield RecentEvents("fault messages (f: all)")
        yield Footer()

    def __init__(self) -> None:
        super().__init__()
        self.reader: Worker[None] | None = None
        #: The 1-degree bins each joint's readings have visited (360, 6): its swept arc.
        self.visited = np.zeros((360, 6), dtype=bool)

    def on_mount(self) -> None:
        if self.session.reidentify:  # nothing is read: no angles, no tip
            self.say(f"RE-IDENTIFY - {identify_word(self.session)}", "step", "")
            self.query_one(JointAngles).display = False
            self.query_one("#status").display = False
            return
        self.say(*live_banner(NO_STATUS, None))

    def on_screen_resume(self) -> None:
        if self.session.reidentify:  # --reidentify: nothing is read or captured
            return
        if self.reader is None or not self.reader.is_running:  # not back from a dialog
            self.start()

    def start(self) -> None:
        """Start reading the encoders (a method, so a test can show fixed readings instead)."""
        self.reader = self.read_encoders()

    def on_screen_suspend(self) -> None:
        if not self.covered():
            self.workers.cancel_node(self)

    @work(thread=True, exclusive=True, exit_on_error=False, name="encoder reader")
    def read_encoders(self) -> None:
        cancelled = get_current_worker().cancelled_event
        with self.armcal.encoders.hold(cancelled) as held:
            if held:
                try:
                    read_live(
                        self.session.open_source,
                        lambda r: self.post_message(self.Reading(r)),
                        cancelled,
                        answer_timeout_s=self.session.source.answer_timeout_s,
                    )
                except NoAnswerError as err:
                    raise self.session.source.never_answered(err) from err

    def on_live_screen_reading(self, message: Reading) -> None:
        self.show_reading(message.reading)

    def show_reading(self, reading: LiveReading) -> None:
        sample = reading.sample
        events = (
            [reading.fault] if reading.fault is not None else list(sample.events if sample else ())
        )
        new = self.incidents.update(events)
        self.log_faults([e.message for e in new])
        self.query_one(RecentEvents).add([e.message for e in new])
        faults = self.query_one(FaultPanel)
        faults.counts = reading.fault_counts
        incidents = list(self.incidents.by_number.values())
        faults.lines = tuple(incident_lines(incidents, capturing=False))
        faults.active = reading.fault is not None or bool(new)
        angles = self.query_one(JointAngles)
        if reading.fault is not None:
            angles.status = joint_status(angles.status, (reading.fault,))
            angles.stale = True
            self.say(*live_banner(angles.status, reading.fault))
            return
        assert sample is not None
        angles.angles_deg = tuple(float(a) for a in sample.angles_deg)
        bins = np.floor(np.mod(sample.angles_deg, 360.0)).astype(int) % 360
        self.visited[bins, np.arange(6)] = True
        angles.swept_deg = swept_deg(self.visited)
        angles.status = tuple(s.name or "OK" for s in sample.status)
        angles.stale = False
        tip = tip_points(self.session.display_params, sample.angles_deg[None])[0, 0]
        self.query_one(TipPosition).tip_mm = (float(tip[0]), float(tip[1]), float(tip[2]))
        self.say(*live_banner(angles.status, None))


def swept_deg(visited: np.ndarray) -> tuple[float, ...]:
    """Per joint, the arc (deg) its visited 1-degree bins (360, 6) cover, wrap-aware
    (:func:`armcal.acquisition.guidance.joint_coverage_deg` of the bins' centres)."""
    return tuple(
        float(joint_coverage_deg(np.flatnonzero(visited[:, j])[:, None] + 0.5)[0])
        for j in range(visited.shape[1])
    )


def joint_status(previous: Sequence[str], faults: Sequence[FaultEvent]) -> tuple[str, ...]:
    """``previous`` with every joint a fault names marked FAULT."""
    named = {f.joint for f in faults}
    return tuple("FAULT" if j in named else s for j, s in enumerate(previous, start=1))


#: The events the banner's detail tells, each staying until the next: the prompts and what the
#: operator must react to (the rest, "hold still", "captured", is in the latest events).
TOLD = frozenset(
    {
        EventKind.PROMPT,
        EventKind.DUPLICATE,
        EventKind.OUTLIER,
        EventKind.OFF_SEAT,
        EventKind.SEAT_FULL,
        EventKind.SEAT_CHANGED,
        EventKind.UNDONE,
        EventKind.DONE,
    }
)


#: Of those, the ones of more weight (what the operator must react to, and a change of seat,
#: the seat prompts among them): the guide's advice and the other prompts never replace one, the
#: next of them or a captured pose (the operator moved on) does; "pose undone" is not gone half a
#: second later.
HEAVY = frozenset(
    {
        EventKind.DUPLICATE,
        EventKind.OUTLIER,
        EventKind.OFF_SEAT,
        EventKind.UNDONE,
        EventKind.SEAT_FULL,
        EventKind.SEAT_CHANGED,
        EventKind.DONE,
    }
)


def heavy(event: CaptureEvent) -> bool:
    """The event is of :data:`HEAVY` weight: one of those kinds, or a seat prompt."""
    seat_prompt = event.instruction is not None and event.instruction.get("op") == "seat"
    return event.kind in HEAVY or (event.kind is EventKind.PROMPT and seat_prompt)


@dataclass(frozen=True)
class CaptureView:
    """What the capture screen shows of one moment of the run: the runner's progress and
    events, the latest state of the run's recent fault incidents, the incident counts, and
    each joint's coverage (deg) in the current seat (None: fewer than 2 poses there), and what
    the guide forecasts."""

    progress: Progress
    events: Sequence[CaptureEvent]
    incidents: Sequence[FaultEvent]
    fault_counts: Mapping[str, int]
    coverage_deg: tuple[float, ...] | None = None
    #: A guided capture's latest forecast, whether it beats the target, the poses it needs.
    forecast: Update | None = None
    reached: bool = False
    needed: PosesNeeded | None = None
    #: Whose parameters the tip and seat F are computed with (None: the session's).
    basis: str | None = None


class CaptureScreen(ArmScreen):
    """The acquisition: the step and next action, a bar per seat with the pace, the live
    single-point error, the angles, the faults and the latest events of an
    :class:`AcquisitionRunner` (the runner ``armcal acquire`` uses), driven by keys."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("enter", "confirm_seat", "Seated"),
        Binding("n", "next_seat", "Next"),
        Binding("u", "undo", "Undo"),
        Binding("f", "fault_log", "Faults"),
        *(Binding(str(k), f"select_seat({k - 1})", f"Seat {k}", show=False) for k in range(1, 10)),
    ]

    class Update(Message):
        def __init__(self, view: CaptureView) -> None:
            super().__init__()
            self.view = view

    class Ended(Message):
        def __init__(self, result: RunResult) -> None:
            super().__init__()
            self.result = result

    #: The actions whose offer follows the capture's state (the digits follow ``n``).
    STATEFUL = ("confirm_seat", "next_seat", "undo", "fault_log")

    def __init__(self) -> None:
        super().__init__()
        self.runner: AcquisitionRunner | None = None
        #: The banner's detail tells a HEAVY event (see there).
        self.detail_heavy = False
        #: The latest snapshot shown (None before the runner's first).
        self.progress: Progress | None = None
        #: The seat the latest seat prompt (the guide's, the capture's) sent the probe to.
        self.asked_seat: str | None = None

    def settings_text(self) -> str:
        capture = self.session.capture
        seats = ",".join(capture.seats)
        keys = f" (keys 1-{len(capture.seats)})" if len(capture.seats) > 1 else ""
        mode = "auto" if capture.auto_seat else "manual"
        return (
            f"seats {seats}{keys}, {capture.poses_per_seat} poses each, {mode} seat change; "
            f"journal {self.session.journal_path}; encoders {self.session.source_name}"
        )

    def compose(self) -> ComposeResult:
        yield Banner()
        yield Para(self.settings_text(), id="settings")
        yield SeatBars()
        coverage = Coverage()
        coverage.set_reactive(Coverage.swing_deg, DEFAULT_SWING_DEG)
        yield coverage
        forecast = GuidedForecast(classes="-off" if self.session.target_um is None else "")
        forecast.set_reactive(GuidedForecast.target_um, self.session.target_um)
        yield forecast
        yield SinglePointError()
        with Horizontal(id="body"):
            with Vertical(id="side"):
                yield JointAngles()
                yield FaultPanel()
            yield RecentEvents("latest events")
        yield Footer()

    def on_screen_resume(self) -> None:
        if self.runner is not None:  # back from a dialog: the run went on
            return
        resumed = resumed_text(self.session)
        self.say("Starting the capture...", "step", resumed)
        if resumed:  # said where it stays: the settings line
            self.query_one("#settings", Para).body = f"{self.settings_text()}; {resumed}"
        self.start()

    def start(self) -> None:
        """Start the runner (a method, so a test can show fixed progress instead)."""
        if self.session.reidentify:
            self.say(
                f"NOTHING TO CAPTURE - {identify_word(self.session)}",
                "step",
                f"--reidentify: journal {self.session.journal_path}",
            )
            return
        feed = _CaptureFeed(self)
        try:
            acquisition = new_acquisition(self.session, feed)
        except ArmcalError as err:
            self.say("CANNOT CAPTURE - fix the journal or the options", "fail", str(err))
            return
        self.runner = feed.runner = acquisition.runner
        feed.acquisition = acquisition
        self.capture(acquisition)

    def on_screen_suspend(self) -> None:
        if self.covered():
            return
        if self.runner is not None:
            self.runner.stop()
        self.runner = None
        self.refresh_bindings()

    def capturing(self) -> bool:
        """A capture is under way (quitting stops it)."""
        return self.runner is not None and (
            self.progress is None or self.progress.state is not CaptureState.DONE
        )

    def resume_text(self) -> str:
        """What quitting mid-capture keeps, and how to go on (the quit question)."""
        poses = 0 if self.progress is None else sum(self.progress.counts.values())
        return (
            f"Stop the capture and quit?\nThe journal {self.session.journal_path} keeps its "
            f"{plural(poses, 'pose')}: run the same armcal tui command again and the capture "
            "resumes where it stopped.\n\ny or q: stop and quit (exit 130)    n or Esc: go on"
        )

    # --- keys -------------------------------------------------------------------------------

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """Only the keys that do something now are enabled and shown."""
        progress = self.progress
        if action == "fault_log":
            return bool(self.fault_log)
        if action not in ("confirm_seat", "next_seat", "select_seat", "undo"):
            return True
        if self.runner is None or progress is None:
            return False
        seats = self.session.capture.seats
        if action == "confirm_seat":
            return progress.state is CaptureState.WAIT_SEAT
        if action == "undo":
            return sum(progress.counts.values()) > 0
        if action == "next_seat":
            return progress.state is not CaptureState.DONE and len(seats) > 1
        index = parameters[0]
        return (
            progress.state is not CaptureState.DONE
            and isinstance(index, int)
            and index < len(seats)
        )

    def action_confirm_seat(self) -> None:
        if self.runner is not None:
            self.runner.confirm_seat()

    def action_next_seat(self) -> None:
        """``n``: with a manual seat change, the probe is on its way: Enter confirms it."""
        if self.runner is not None:
            self.runner.next_seat(seated=self.session.capture.auto_seat)

    def action_select_seat(self, index: int) -> None:
        """Digit k: the probe goes to the k-th seat of ``--seats`` (Enter confirms it with a
        manual seat change; a seat name on ``armcal acquire``'s stdin)."""
        seats = self.session.capture.seats
        if self.runner is not None and index < len(seats):
            self.runner.select_seat(seats[index], seated=self.session.capture.auto_seat)

    def action_undo(self) -> None:
        if self.runner is not None:
            self.runner.undo_last()

    # --- the worker and its messages --------------------------------------------------------

    @work(thread=True, exclusive=True, exit_on_error=False, name="acquisition")
    def capture(self, acquisition: Acquisition) -> None:
        """The run, read through the runner's one reopening reader (failed opens are its
        incidents, retried); a source without an answer timeout whose first open fails raises,
        and :meth:`on_worker_state_changed` shows it."""
        worker = get_current_worker()
        with self.armcal.encoders.hold(worker.cancelled_event) as held:
            if held and not worker.is_cancelled:
                self.post_message(self.Ended(acquisition.run().result))

    def on_capture_screen_update(self, message: Update) -> None:
        self.show_update(message.view)

    def show_update(self, view: CaptureView) -> None:
        """Show one snapshot of the runner. The capture is paused while an incident goes on
        with no sample since it began: its joint is red and every angle stale."""
        progress = view.progress
        self.progress = progress
        new = self.incidents.update(view.incidents)
        self.log_faults([f.message for f in new])
        stalled = self.incidents.stalling(progress.sample_s)
        pause = stalled[-1] if stalled else None
        self.query_one(RecentEvents).add([event_line(event) for event in view.events])
        banner = self.query_one(Banner)
        for event in view.events:
            if event.kind is EventKind.CAPTURED:
                self.detail_heavy = False
            elif event.kind in TOLD and (heavy(event) or not self.detail_heavy):
                banner.detail, self.detail_heavy = event.message, heavy(event)
        for event in view.events:
            if event.instruction is not None and event.instruction.get("op") == "seat":
                self.asked_seat = str(event.instruction.get("seat"))
        if self.asked_seat == progress.seat:  # the capture is there now
            self.asked_seat = None
        self.say(*capture_banner(progress, self.session.capture, pause, self.asked_seat))
        bars = self.query_one(SeatBars)
        bars.seat, bars.counts = progress.seat, progress.counts
        bars.poses_per_seat = progress.poses_per_seat
        bars.poses_per_min, bars.time_left_s = progress.poses_per_min, progress.time_left_s
        error = self.query_one(SinglePointError)
        error.seat, error.basis = progress.seat, view.basis or self.session.display_basis
        error.live_error_mm, error.seat_f_mm = progress.live_error_mm, progress.seat_f_mm
        error.duplicates = progress.duplicates
        error.radius_mm = self.session.capture.seat_radius_mm
        coverage = self.query_one(Coverage)
        coverage.seat, coverage.covered_deg = progress.seat, view.coverage_deg
        self.show_forecast(view, progress)
        angles = self.query_one(JointAngles)
        angles.angles_deg = progress.angles_deg
        fresh = ("OK",) * 6 if progress.angles_deg is not None else NO_STATUS
        angles.status = joint_status(fresh, stalled)
        angles.stale = pause is not None
        panel = self.query_one(FaultPanel)
        if view.fault_counts:
            panel.counts = dict(view.fault_counts)
        panel.lines = tuple(incident_lines(list(self.incidents.by_number.values())))
        panel.active = pause is not None or bool(new)
        self.refresh_keys()

    def show_forecast(self, view: CaptureView, progress: Progress) -> None:
        """The guided capture's latest forecast against the target, the range of poses it
        needs, and why it has not moved while a new seat has too few poses to fit."""
        shown = self.query_one(GuidedForecast)
        update = view.forecast
        if update is not None and update.forecast is not None:
            prediction = update.forecast.prediction
            shown.poses, shown.point_um = update.poses, prediction.worst_point_um
            shown.length_um, shown.reached = prediction.worst_length_um, view.reached
        short = {s: n for s, n in progress.counts.items() if 0 < n < MIN_TRAIN_PER_SEAT}
        shown.waiting = (
            "forecast waits for "
            + ", ".join(f"{MIN_TRAIN_PER_SEAT} poses in {s} ({n} so far)" for s, n in short.items())
            if short
            else ""
        )
        needed, ceiling = view.needed, self.session.capture.max_poses
        shown.notice = "" if needed is None or view.reached else needed_text(needed, ceiling)

    def on_capture_screen_ended(self, message: Ended) -> None:
        result = message.result
        self.runner = None
        if result.complete and self.query_one(GuidedForecast).reached:
            target = self.session.target_um
            self.say(
                f"TARGET {target:g} um REACHED - the capture is done; press i to calibrate", "done"
            )
        elif result.complete:
            self.say("DONE - every seat has its poses; press i to calibrate", "done")
        else:
            self.say("STOPPED - the journal keeps its poses; press l, then c to go on", "step")
        self.query_one(
            Banner
        ).detail = f"{plural(result.poses, 'pose')}, {plural(result.faults, 'fault')}"
        angles = self.query_one(JointAngles)
        angles.angles_deg, angles.status, angles.stale = None, NO_STATUS, False  # closed
        panel = self.query_one(FaultPanel)  # nothing captured now: no pose is being dropped
        panel.lines = tuple(
            incident_lines(list(self.incidents.by_number.values()), capturing=False)
        )
        self.refresh_bindings()


def event_line(event: CaptureEvent) -> str:
    """An event as the latest events show it: a forecast short ("pred 7.1 / 11.9 um, 186
    poses": point / length, as the forecast line above names them), so that it fits the narrow
    panel at 80 columns; the others as said."""
    figures = event.figures or {}
    point, length, poses = (figures.get(k) for k in ("worst_point_um", "worst_length_um", "poses"))
    if event.kind is not EventKind.PREDICTION or not isinstance(point, float):
        return event.message
    both = f"{point:.1f}" + (f" / {length:.1f}" if isinstance(length, float) else "")
    return f"pred {both} um, {poses} poses"


def this_run_pace(progress: Progress, poses: Sequence[CapturedPose], since_s: float) -> Progress:
    """``progress`` with the current seat's pace over this run's poses only (a resumed
    journal's poses of an earlier run are hours old: they would make the pace a crawl)."""
    times = [p.timestamp_s for p in poses if p.seat == progress.seat and p.timestamp_s >= since_s]
    times = times[-PACE_POSES:]
    if len(times) < 2 or times[-1] <= times[0]:
        return dataclasses.replace(progress, poses_per_min=None, time_left_s=None)
    per_min = 60.0 * (len(times) - 1) / (times[-1] - times[0])
    left_s = None
    if progress.poses_per_min and progress.time_left_s is not None:
        remaining = progress.time_left_s * progress.poses_per_min / 60.0
        left_s = 60.0 * remaining / per_min
    return dataclasses.replace(progress, poses_per_min=per_min, time_left_s=left_s)


class _CaptureFeed:
    """The runner's progress callback (on the runner's thread): posts an update carrying the
    faults journaled since the previous call, so the screen can flag their joints."""

    #: Incidents sent with each update: the journal's latest (it keeps each one's latest state).
    RECENT = 20

    def __init__(self, screen: CaptureScreen) -> None:
        self.screen = screen
        self.runner: AcquisitionRunner | None = None
        self.acquisition: Acquisition | None = None
        #: Incidents of earlier runs (in a resumed journal) are not this run's to show.
        self.since_s = time.time()

    def __call__(self, progress: Progress, events: Sequence[CaptureEvent]) -> None:
        runner = self.runner
        assert runner is not None
        if get_current_worker().is_cancelled:  # the app is closing or the screen restarted
            runner.stop()
        journal = runner.journal
        recent = [f for f in journal.faults[-self.RECENT :] if f.timestamp_s >= self.since_s]
        counts = dict(journal.fault_counts)
        seat = [p.readings_deg for p in runner.machine.poses if p.seat == progress.seat]
        coverage = tuple(joint_coverage_deg(np.array(seat))) if len(seat) >= 2 else None
        guide = None if self.acquisition is None else self.acquisition.guide
        progress = this_run_pace(progress, runner.machine.poses, self.since_s)
        view = CaptureView(progress, tuple(events), tuple(recent), counts, coverage)
        if guide is not None:
            latest = guide.latest
            fit = None if latest is None or latest.forecast is None else latest.forecast.parameters
            view = dataclasses.replace(
                view,
                forecast=latest,
                reached=guide.reached(),
                needed=guide.needed,
                # the guide's live fit is the machine's display parameters from its first
                basis=None if fit is None else "live fit",
            )
        self.screen.post_message(CaptureScreen.Update(view))
