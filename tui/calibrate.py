"""The calibrate screen: identify from the captured journal in a worker, with the stages as a
checklist, then the result card (verdict, before/after, parameter changes, the file written),
the pictures and the detail. Writing over an existing parameter file asks first."""

from __future__ import annotations

import time
from typing import ClassVar

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Container, VerticalScroll
from textual.message import Message
from textual.timer import Timer
from textual.widgets import Footer, Static
from textual.worker import Worker, get_current_worker

from armcal import api
from armcal.base import exit_status
from armcal.base.errors import ArmcalError, Cancelled
from armcal.calib.identify import Identification
from armcal.calib.posedata import PoseData
from armcal.tui.captured import captured, journal_text, shortfall
from armcal.tui.overwrite import OverwriteQuestion
from armcal.tui.pace import IdentifyPace
from armcal.tui.result import (
    card_lines,
    detail,
    next_command,
    picture_lines,
    where_it_went,
    written_text,
)
from armcal.tui.screens import ArmScreen
from armcal.tui.widgets import Banner, IdentifyStages, Para, ResultCard, plain
from armcal.tui.writing import WriteOutcome, write_result

#: The result card's width beside its pictures on a -huge screen (armcal.tcss #card).
CARD_COLUMNS = 82


class CalibrateScreen(ArmScreen):
    """Identify the parameters from the captured journal in a worker, show the result card,
    write the parameter file (``armcal calibrate``'s identification and file)."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("r", "identify", "Run identification"),
        Binding("x", "cancel", "Cancel"),
        Binding("v", "verify", "Verify"),
    ]

    class Step(Message):
        def __init__(
            self, stage: api.Stage, iteration: int, best_f_mm: float, time_left_s: float | None
        ) -> None:
            super().__init__()
            self.stage, self.iteration, self.best_f_mm = stage, iteration, best_f_mm
            self.time_left_s = time_left_s

    class Finished(Message):
        def __init__(self, result: Identification | None, data: PoseData) -> None:
            super().__init__()
            self.result, self.data = result, data

    class Written(Message):
        """The report worker's end: what was written, or why not and the exit status."""

        def __init__(self, outcome: WriteOutcome) -> None:
            super().__init__()
            self.outcome = outcome

    def __init__(self) -> None:
        super().__init__()
        self.worker: Worker[None] | None = None
        #: The stages of the identification under way, in order.
        self.stages: tuple[api.Stage, ...] = ()
        #: The latest identification, judged (None before one).
        self.result: api.CalibrationResult | None = None
        self.data: PoseData | None = None
        #: What the latest result's report worker wrote (None: not yet).
        self.finished: api.Finished | None = None
        #: The report worker (the parameter file, the report, the record) while it runs.
        self.writer: Worker[None] | None = None
        self.writing_since_s = 0.0
        self.ticker: Timer | None = None
        self.ready = False
        #: Data hashes of the poses already recorded from here: identified again, a record of
        #: them says ``reidentified``.
        self.recorded: set[str] = set()

    def compose(self) -> ComposeResult:
        settings, tolerances = self.session.identify, self.session.tolerances
        lengths = ", ".join(f"{r.label()} = {r.length_mm:g} mm" for r in self.session.lengths)
        yield Banner()
        yield Para(
            f"algorithm {settings.algorithm}, {settings.swarm.iterations} swarm iterations, "
            f"{settings.holdout_fraction:g} held out; bar {lengths or 'none'}; "
            f"tolerances {1000 * tolerances.point_mm:g}/{1000 * tolerances.length_mm:g} um "
            f"(point/length); writes {self.session.out_path}",
            id="settings",
        )
        yield Para(id="journal")
        yield IdentifyStages()
        with VerticalScroll(id="result"):
            with Container(id="card-and-figures"):  # side by side on a very wide terminal
                yield ResultCard()
                yield Static(id="figures")
            yield Para(id="detail")
        yield Footer()

    def on_screen_resume(self) -> None:
        if self.worker is not None and self.worker.is_running:
            return
        self.query_one("#journal", Para).body = journal_text(self.session)
        if self.result is None:
            self._say_ready()
        self.refresh_bindings()

    def _say_ready(self) -> None:
        data = self._complete_data()
        if data is not None:
            self.say(f"Calibrate - {len(data)} poses ready; press r to identify", "step", "")

    # --- keys -------------------------------------------------------------------------------

    def busy(self) -> bool:
        """An identification or the report worker runs."""
        return any(w is not None and w.is_running for w in (self.worker, self.writer))

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        running = self.worker is not None and self.worker.is_running
        if action == "identify":
            return not self.busy() and self.ready
        if action == "cancel":
            return running
        if action == "verify":
            return not self.busy() and self.verifiable()
        return True

    def verifiable(self) -> bool:
        """The latest result passed and its parameter file is written: it can be verified."""
        done = self.finished
        return (
            done is not None
            and done.parameter_file is not None
            and done.verdict is not None
            and done.verdict.passed
        )

    def action_verify(self) -> None:
        """``v``: ``armcal verify``'s check of the file just written, on the same screen."""
        if self.verifiable():
            self.app.switch_screen("verify")

    def action_identify(self) -> None:
        if self.busy():
            return
        data = self._complete_data()
        if data is None:
            return
        self.show_start()
        self.worker = self.run_identify(data)
        self.refresh_bindings()

    def show_start(self) -> None:
        """The checklist of the stages to come; the previous result cleared."""
        settings = self.session.identify
        stages = self.query_one(IdentifyStages)
        self.stages = api.stages(settings)
        stages.stages = tuple(stage.label(settings.algorithm) for stage in self.stages)
        stages.current, stages.finished, stages.best_f_mm = 0, False, None
        stages.iterations = settings.swarm.iterations
        self.result = self.finished = None
        for part in ("#card", "#figures"):
            self.query_one(part, Static).update("")
        self.query_one("#detail", Para).body = ""
        self.say("Identifying - x cancels", "running", "")

    def action_cancel(self) -> None:
        if self.worker is not None and self.worker.is_running:
            self.worker.cancel()

    def decide(self) -> None:
        """Write the result, asking first when it would replace a file; whatever the answer,
        the attempt is reported and recorded (a kept file: the record says it was not
        written)."""
        out = self.session.out_path
        if not out.exists():
            self.write(write_parameters=True)
            return
        assert self.result is not None
        question = OverwriteQuestion.over(self.session, self.result.verdict)
        self.query_one(Banner).detail = f"{out} exists: write over it? (y/n)"
        self.app.push_screen(question, lambda yes: self.write(write_parameters=bool(yes)))

    def write(self, *, write_parameters: bool) -> None:
        """Write in a worker (the report takes seconds), a progress line in the banner."""
        self.writing_since_s = time.monotonic()
        self.writer = self.run_finish(write_parameters)
        self._say_writing()
        self.ticker = self.set_interval(1.0, self._say_writing)
        self.refresh_bindings()

    def _say_writing(self) -> None:
        spent = time.monotonic() - self.writing_since_s
        self.query_one(
            Banner
        ).detail = f"writing the report (report.pdf, report.html) and the record... {spent:.0f} s"

    # --- the worker and its messages --------------------------------------------------------

    @work(thread=True, exclusive=True, exit_on_error=False, name="identification")
    def run_identify(self, data: PoseData) -> None:
        worker = get_current_worker()
        session = self.session
        pace = IdentifyPace(session.identify.swarm.iterations)

        def step(stage: api.Stage, iteration: int, best_f_mm: float) -> None:
            shown, left_s = pace.step(stage, iteration)
            if shown:
                self.post_message(self.Step(stage, iteration, best_f_mm, left_s))

        try:
            result = api.identify(
                data,
                session.profile,
                lengths=session.lengths,
                settings=session.identify,
                job=api.JobContext(cancel=worker.cancelled_event, stages=step),
            )
        except Cancelled:
            result = None
        self.post_message(self.Finished(result, data))

    def on_calibrate_screen_step(self, message: Step) -> None:
        self.show_step(message.stage, message.iteration, message.best_f_mm, message.time_left_s)

    def show_step(
        self, stage: api.Stage, iteration: int, best_f_mm: float, time_left_s: float | None
    ) -> None:
        stages = self.query_one(IdentifyStages)
        stages.current = self.stages.index(stage)
        stages.iteration, stages.time_left_s = iteration, time_left_s
        stages.best_f_mm = best_f_mm
        name = stages.stages[stages.current]
        self.say(
            f"Identifying - stage {stages.current + 1} of {len(stages.stages)}: {name}; x cancels",
            "running",
        )

    def on_calibrate_screen_finished(self, message: Finished) -> None:
        if message.result is None:
            self.say("CANCELLED - nothing written; press r to identify again", "fail")
            self.refresh_bindings()
            return
        self.show_result(message.result, message.data)
        self.decide()

    def show_result(self, result: Identification, data: PoseData) -> None:
        """The card first (verdict, before/after, changes), then the pictures and detail."""
        self.result = api.CalibrationResult.judged(result, self.session.tolerances)
        self.data, judged = data, self.result.verdict
        stages = self.query_one(IdentifyStages)
        stages.finished, stages.best_f_mm = True, result.after["train"].objective_mm
        nominal, width = self.session.profile.nominal, min(self.size.width, CARD_COLUMNS) - 4
        self.query_one(ResultCard).show(card_lines(result, judged, nominal, width))
        pictures = picture_lines(nominal, result.parameters, data)
        self.query_one("#figures", Static).update(plain("\n".join(pictures)))
        self.query_one("#detail", Para).body = "\n".join(detail(result))
        self.say(judged.line(), "done" if judged.passed else "fail", "")
        self.refresh_bindings()

    @work(thread=True, exclusive=True, exit_on_error=False, name="report")
    def run_finish(self, write_parameters: bool) -> None:
        """The parameter file (unless kept), the report and the record, as calibrate's."""
        assert self.result is not None and self.data is not None
        sha = self.result.identification.data_sha256
        again = self.session.reidentify or sha in self.recorded
        outcome = write_result(
            self.session,
            self.result,
            self.data,
            write_parameters=write_parameters,
            reidentified=again,
        )
        if outcome.finished is not None:
            self.recorded.add(sha)
        self.post_message(self.Written(outcome))

    def on_calibrate_screen_written(self, message: Written) -> None:
        if self.ticker is not None:
            self.ticker.stop()
        finished = message.outcome.finished
        if finished is None:
            self.armcal.status = message.outcome.status
            self.say("NOT WRITTEN - why below; r tries again", "fail", message.outcome.error)
            self.refresh_bindings()
            return
        passed = finished.verdict is not None and finished.verdict.passed
        self.armcal.status = exit_status.DONE if passed else exit_status.CALIBRATION_FAILED
        self.finished = finished
        self.show_written(finished)

    def show_written(self, finished: api.Finished) -> None:
        """Where everything went, on top of the card."""
        self.query_one(Banner).detail = written_text(finished)
        went = where_it_went(finished, next_command(finished, self.session))
        self.query_one(ResultCard).show_written(went)
        self.refresh_bindings()

    def worker_failed(self, text: str) -> None:
        self.say("CANNOT CALIBRATE - why below; c captures more poses, r tries again", "fail", text)
        self.refresh_bindings()

    # --- the journal ------------------------------------------------------------------------

    def _complete_data(self) -> PoseData | None:
        """The journal's poses when every seat has its least (as ``armcal calibrate`` requires);
        else None, and the banner says what to do."""
        self.ready = False
        try:
            journal, machine = captured(self.session)
        except ArmcalError as err:
            self.say("NOTHING TO CALIBRATE - capture the poses first: press c", "step", str(err))
            return None
        counts = shortfall(self.session, machine)
        if counts:
            self.say(
                "CAPTURE INCOMPLETE - finish it on the capture screen: press c",
                "step",
                f"capture incomplete ({counts} poses)",
            )
            return None
        self.ready = True
        return journal.pose_data()
