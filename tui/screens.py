"""The three screens, each owning one workflow: watch the encoders, capture poses, identify.

Blocking work runs in thread workers that post messages; only the handlers on the app's
thread touch widgets. A screen's encoder worker runs while the screen is shown: switching away
stops it (the capture's journal is saved) and switching back resumes (the journal continues).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, ClassVar, cast

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import VerticalScroll
from textual.message import Message
from textual.screen import Screen
from textual.widgets import Footer, Header, Sparkline, Static
from textual.worker import Worker, WorkerState, get_current_worker

from acquisition.capture import (
    CaptureEvent,
    CaptureMachine,
    CaptureState,
    EventKind,
    Progress,
)
from acquisition.journal import Journal, read_journal
from acquisition.runner import AcquisitionRunner, RunResult
from armcal.commands.solve import parameter_file, summary
from armcal.errors import ArmcalError
from calib.identify import identify
from calib.kinematics import tip_points
from calib.paramfile import write_parameter_file
from calib.posedata import PoseData
from drivers.base import FaultEvent
from drivers.errors import DriverError
from tui.session import LiveReader, LiveReading, Session, new_runner
from tui.widgets import (
    CaptureProgress,
    FaultPanel,
    IdentifyProgress,
    JointAngles,
    Prompt,
    RecentEvents,
    SinglePointError,
    TipPosition,
)

if TYPE_CHECKING:
    from tui.app import ArmcalApp

#: Seconds between two identification progress messages (the swarm reports every iteration).
IDENTIFY_REFRESH_S = 0.1


class ArmScreen(Screen[None]):
    """A screen of the armcal app: the session and the encoders' owner come from the app."""

    @property
    def armcal(self) -> ArmcalApp:
        return cast("ArmcalApp", self.app)

    @property
    def session(self) -> Session:
        return self.armcal.session

    def on_worker_state_changed(self, event: Worker.StateChanged) -> None:
        """A worker that raised is shown, never allowed to end the app."""
        error = event.worker.error
        if event.state is WorkerState.ERROR and error is not None:
            why = (
                str(error) if isinstance(error, ArmcalError) else f"{type(error).__name__}: {error}"
            )
            self.worker_failed(f"{event.worker.name} failed: {why}")

    def worker_failed(self, text: str) -> None:
        self.notify(text, severity="error")


class LiveScreen(ArmScreen):
    """Connect and watch: six angles, each encoder's status, the tip and the faults."""

    SUB_TITLE = "live encoders"

    class Reading(Message):
        def __init__(self, reading: LiveReading) -> None:
            super().__init__()
            self.reading = reading

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static(f"encoders: {self.session.source_name}", id="source")
        yield JointAngles()
        yield TipPosition()
        yield FaultPanel()
        yield Footer()

    def on_screen_resume(self) -> None:
        self.read_encoders()

    def on_screen_suspend(self) -> None:
        self.workers.cancel_node(self)

    @work(thread=True, exclusive=True, exit_on_error=False, name="encoder reader")
    def read_encoders(self) -> None:
        cancelled = get_current_worker().cancelled_event
        with self.armcal.encoders.hold(cancelled) as held:
            if held:
                reader = LiveReader(
                    self.session.open_source,
                    lambda r: self.post_message(self.Reading(r)),
                    cancelled,
                )
                reader.run()

    def on_live_screen_reading(self, message: Reading) -> None:
        reading = message.reading
        faults = self.query_one(FaultPanel)
        faults.counts = reading.fault_counts
        angles = self.query_one(JointAngles)
        if reading.fault is not None:
            faults.last, faults.active = reading.fault.message, True
            angles.status = joint_status(angles.status, (reading.fault,))
            return
        sample = reading.sample
        assert sample is not None
        faults.active = bool(sample.events)
        if sample.events:
            faults.last = sample.events[-1].message
        angles.angles_deg = tuple(float(a) for a in sample.angles_deg)
        angles.status = tuple(s.name or "OK" for s in sample.status)
        tip = tip_points(self.session.display_params, sample.angles_deg[None])[0, 0]
        self.query_one(TipPosition).tip_mm = (float(tip[0]), float(tip[1]), float(tip[2]))


def joint_status(previous: Sequence[str], faults: Sequence[FaultEvent]) -> tuple[str, ...]:
    """``previous`` with every joint a fault names marked FAULT."""
    named = {f.joint for f in faults}
    return tuple("FAULT" if j in named else s for j, s in enumerate(previous, start=1))


class CaptureScreen(ArmScreen):
    """The acquisition: the prompts, counts, live single-point error, angles and faults of an
    :class:`AcquisitionRunner` (the runner ``armcal acquire`` uses), driven by keys."""

    SUB_TITLE = "capture"

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("enter", "confirm_seat", "Probe seated"),
        Binding("n", "next_seat", "Next seat"),
        *(Binding(str(k), f"select_seat({k - 1})", f"Seat {k}", show=False) for k in range(1, 10)),
    ]

    class Update(Message):
        """The runner's progress, with the faults journaled since the previous update."""

        def __init__(
            self,
            progress: Progress,
            events: Sequence[CaptureEvent],
            faults: Sequence[FaultEvent],
            fault_counts: dict[str, int],
        ) -> None:
            super().__init__()
            self.progress = progress
            self.events = tuple(events)
            self.faults = tuple(faults)
            self.fault_counts = fault_counts

    class Ended(Message):
        def __init__(self, result: RunResult) -> None:
            super().__init__()
            self.result = result

    def __init__(self) -> None:
        super().__init__()
        self.runner: AcquisitionRunner | None = None

    def compose(self) -> ComposeResult:
        capture = self.session.capture
        yield Header()
        yield Static(
            f"journal {self.session.journal_path}   seats {','.join(capture.seats)}, "
            f"{capture.poses_per_seat} poses each (keys 1-{len(capture.seats)} select a seat)   "
            f"encoders {self.session.source_name}",
            id="settings",
        )
        yield Prompt()
        yield CaptureProgress()
        yield SinglePointError()
        yield JointAngles()
        yield FaultPanel()
        yield RecentEvents()
        yield Footer()

    def on_screen_resume(self) -> None:
        feed = _CaptureFeed(self)
        try:
            self.runner = feed.runner = new_runner(self.session, feed)
        except ArmcalError as err:
            self.say(f"cannot start the capture: {err}", "fault")
            return
        self.capture(self.runner)

    def on_screen_suspend(self) -> None:
        if self.runner is not None:
            self.runner.stop()
        self.runner = None

    def action_confirm_seat(self) -> None:
        if self.runner is not None:
            self.runner.confirm_seat()

    def action_next_seat(self) -> None:
        if self.runner is not None:
            self.runner.next_seat()

    def action_select_seat(self, index: int) -> None:
        """Digit k: the probe is in the k-th seat of ``--seats`` (as a seat name on stdin)."""
        seats = self.session.capture.seats
        if self.runner is not None and index < len(seats):
            self.runner.select_seat(seats[index])

    @work(thread=True, exclusive=True, exit_on_error=False, name="acquisition")
    def capture(self, runner: AcquisitionRunner) -> None:
        worker = get_current_worker()
        fault: FaultEvent | None = None
        with self.armcal.encoders.hold(worker.cancelled_event) as held:
            while held and not worker.is_cancelled:
                try:
                    result = runner.run()
                except DriverError as err:  # only the first open may fail: retry it
                    fault = fault or FaultEvent.from_error(err)  # failures in a row: 1 incident
                    runner.journal.add_fault(fault)
                    counts = dict(runner.journal.fault_counts)
                    self.post_message(self.Update(runner.machine.progress(), (), (fault,), counts))
                    worker.cancelled_event.wait(runner.reopen_interval_s)
                    continue
                self.post_message(self.Ended(result))
                return

    def on_capture_screen_update(self, message: Update) -> None:
        progress = message.progress
        self.query_one(RecentEvents).add([event.message for event in message.events])
        # the prompt keeps the operator's instruction; faults have their own panel
        told = [e for e in message.events if e.kind is not EventKind.FAULT]
        if told:
            self.say(told[-1].message, told[-1].kind.value)
        counts = self.query_one(CaptureProgress)
        counts.seat, counts.counts = progress.seat, progress.counts
        counts.poses_per_seat, counts.duplicates = progress.poses_per_seat, progress.duplicates
        counts.state = progress.state.value.replace("_", " ")
        error = self.query_one(SinglePointError)
        error.seat = progress.seat
        error.live_error_mm, error.seat_f_mm = progress.live_error_mm, progress.seat_f_mm
        angles = self.query_one(JointAngles)
        angles.angles_deg = progress.angles_deg
        fresh = ("OK",) * 6 if progress.angles_deg is not None else angles.status
        angles.status = joint_status(fresh, message.faults)
        faults = self.query_one(FaultPanel)
        if message.fault_counts:
            faults.counts = message.fault_counts
        faults.active = bool(message.faults)
        if message.faults:
            faults.last = message.faults[-1].message

    def on_capture_screen_ended(self, message: Ended) -> None:
        result = message.result
        if result.complete:
            text, kind = "every seat has its poses: press i to calibrate", "done"
        else:
            text, kind = "capture stopped: the journal keeps its poses", "prompt"
        self.say(f"{text} ({result.poses} poses, {result.faults} faults)", kind)

    def say(self, text: str, kind: str) -> None:
        prompt = self.query_one(Prompt)
        prompt.message, prompt.kind = text, kind

    def worker_failed(self, text: str) -> None:
        self.say(text, "fault")


class _CaptureFeed:
    """The runner's progress callback (on the runner's thread): posts an update carrying the
    faults journaled since the previous call, so the screen can flag their joints."""

    def __init__(self, screen: CaptureScreen) -> None:
        self.screen = screen
        self.runner: AcquisitionRunner | None = None
        self.seen: int | None = None

    def __call__(self, progress: Progress, events: Sequence[CaptureEvent]) -> None:
        runner = self.runner
        assert runner is not None
        if get_current_worker().is_cancelled:  # the app is closing or the screen restarted
            runner.stop()
        journal = runner.journal
        total = sum(journal.fault_counts.values())
        new = total - (total if self.seen is None else self.seen)
        self.seen = total
        faults = journal.faults[-new:] if new else []
        counts = dict(journal.fault_counts)
        self.screen.post_message(CaptureScreen.Update(progress, events, faults, counts))


class CalibrateScreen(ArmScreen):
    """Identify the parameters from the captured journal in a worker, show the report, write
    the parameter file (``armcal calibrate``'s identification, report and file)."""

    SUB_TITLE = "calibrate"

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("r", "identify", "Run identification"),
        Binding("x", "cancel", "Cancel"),
    ]

    class Step(Message):
        def __init__(self, stage: str, iteration: int, best_f_mm: float) -> None:
            super().__init__()
            self.stage, self.iteration, self.best_f_mm = stage, iteration, best_f_mm

    class Finished(Message):
        def __init__(self, text: str, state: str) -> None:
            super().__init__()
            self.text, self.state = text, state

    def __init__(self) -> None:
        super().__init__()
        self.worker: Worker[None] | None = None
        #: log10 of the best F (mm) at each progress message, for the sparkline.
        self.history_log_f: list[float] = []

    def compose(self) -> ComposeResult:
        settings = self.session.identify
        lengths = ", ".join(f"{r.label()} = {r.length_mm:g} mm" for r in self.session.lengths)
        yield Header()
        yield Static(
            f"algorithm {settings.algorithm}, {settings.swarm.iterations} swarm iterations, "
            f"{settings.holdout_fraction:g} held out; lengths {lengths or 'none'}; "
            f"writes {self.session.out_path}",
            id="settings",
        )
        yield Static(id="journal")
        yield IdentifyProgress()
        yield Sparkline(id="history")
        with VerticalScroll():
            yield Static(id="report")
        yield Footer()

    def on_screen_resume(self) -> None:
        self.query_one("#journal", Static).update(self._journal_text())

    def action_identify(self) -> None:
        if self.worker is not None and self.worker.is_running:
            return
        data = self._complete_data()
        if data is None:
            return
        progress = self.query_one(IdentifyProgress)
        progress.best_f_mm, progress.state = None, "running"
        self.history_log_f = []
        self.query_one("#history", Sparkline).data = []  # a copy: data changes by replacement
        self.query_one("#report", Static).update("")
        self.worker = self.run_identify(data)

    def action_cancel(self) -> None:
        if self.worker is not None and self.worker.is_running:
            self.worker.cancel()

    @work(thread=True, exclusive=True, exit_on_error=False, name="identification")
    def run_identify(self, data: PoseData) -> None:
        worker = get_current_worker()
        session = self.session
        next_s = 0.0

        def step(stage: str, iteration: int, best_f_mm: float) -> None:
            nonlocal next_s
            if time.monotonic() >= next_s:
                next_s = time.monotonic() + IDENTIFY_REFRESH_S
                self.post_message(self.Step(stage, iteration, best_f_mm))

        result = identify(
            data,
            session.profile,
            lengths=session.lengths,
            settings=session.identify,
            progress=step,
            cancel=worker.cancelled_event,
        )
        if worker.is_cancelled:
            self.post_message(self.Finished("cancelled: no parameter file written", "cancelled"))
            return
        file = parameter_file(result, session.profile.name, session.lengths)
        write_parameter_file(session.out_path, file)
        self.post_message(self.Finished(summary(result, str(session.out_path)), "done"))

    def on_calibrate_screen_step(self, message: Step) -> None:
        progress = self.query_one(IdentifyProgress)
        progress.stage, progress.iteration = message.stage, message.iteration
        progress.best_f_mm = message.best_f_mm
        self.history_log_f.append(math.log10(max(message.best_f_mm, 1e-9)))
        self.query_one("#history", Sparkline).data = list(self.history_log_f)

    def on_calibrate_screen_finished(self, message: Finished) -> None:
        self.query_one(IdentifyProgress).state = message.state
        self.query_one("#report", Static).update(message.text)

    def worker_failed(self, text: str) -> None:
        self.query_one(IdentifyProgress).state = "failed"
        self.query_one("#report", Static).update(text)

    def _journal_text(self) -> str:
        try:
            journal, machine = self._captured()
        except ArmcalError as err:
            return f"{err}: capture the poses first (c)"
        counts = ", ".join(f"{s} {n}" for s, n in machine.counts().items())
        return f"journal {journal.path}: {len(journal.poses)} poses ({counts})"

    def _captured(self) -> tuple[Journal, CaptureMachine]:
        """The journal and a state machine holding its poses (to count and judge them).

        :raises ArmcalError: no journal, a bad one, or one naming other seats.
        """
        journal = read_journal(self.session.journal_path)
        machine = CaptureMachine(
            self.session.capture, self.session.profile.nominal, poses=journal.poses
        )
        return journal, machine

    def _complete_data(self) -> PoseData | None:
        """The journal's poses when every seat is full (as ``armcal calibrate`` requires)."""
        report = self.query_one("#report", Static)
        try:
            journal, machine = self._captured()
        except ArmcalError as err:
            report.update(f"cannot identify: {err}")
            return None
        if machine.state is not CaptureState.DONE:
            counts = ", ".join(f"{s} {n}" for s, n in machine.counts().items())
            report.update(
                f"capture incomplete ({counts} of {self.session.capture.poses_per_seat} per "
                "seat): finish it on the capture screen (c)"
            )
            return None
        return journal.pose_data()
