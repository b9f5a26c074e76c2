"""The calibrate screen: identify from the captured journal in a worker, with the stages as a
checklist, then the result card (verdict, before/after, parameter changes, the file written),
the pictures and the detail. Writing over an existing parameter file asks first."""

from __future__ import annotations

import shlex
import time
from typing import ClassVar

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Container, Vertical, VerticalScroll
from textual.content import Content
from textual.message import Message
from textual.screen import ModalScreen
from textual.timer import Timer
from textual.widgets import Footer, Static
from textual.worker import Worker, get_current_worker

from armcal import api
from armcal.acquisition.capture import CaptureMachine
from armcal.acquisition.journal import Journal, read_journal
from armcal.base import exit_status
from armcal.base.errors import ArmcalError, Cancelled, SecondaryOutputError
from armcal.calib.identify import Identification
from armcal.calib.posedata import PoseData
from armcal.tui.result import (
    TipDeviations,
    comparison_table,
    detail,
    histogram_lines,
    parameter_changes,
    scatter_lines,
    verdict_head,
    where_it_went,
    written_text,
)
from armcal.tui.screens import ArmScreen
from armcal.tui.units import wrap
from armcal.tui.widgets import Banner, IdentifyStages, Para, plain

#: The result card's width beside its pictures on a -huge screen (armcal.tcss #card).
CARD_COLUMNS = 82
#: Seconds between two identification progress messages (the swarm reports every iteration).
IDENTIFY_REFRESH_S = 0.1


class OverwriteQuestion(ModalScreen[bool]):
    """Asks before a parameter file is written over, naming the new result's verdict: y writes
    (the previous is kept as .bak); n, Enter or Escape keep it. Either way the attempt is
    reported and recorded."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("y", "answer(True)", "Write over it"),
        Binding("n", "answer(False)", "Keep it"),
        Binding("enter", "answer(False)", "Keep it", show=False),
        Binding("escape", "answer(False)", "Keep it", show=False),
    ]

    def __init__(self, path: str, verdict: api.Verdict, old_passes: bool) -> None:
        super().__init__()
        self.path, self.verdict, self.old_passes = path, verdict, old_passes

    def text(self) -> str:
        old = " and is not known to have failed" if self.old_passes else ""
        if self.verdict.passed:
            new = "The new result PASSES its tolerances."
        else:
            new = (
                f"The new result FAILED its tolerances ({self.verdict.reason}): do not load it "
                "into the controller."
            )
        return (
            f"{self.path} exists{old}.\n{new}\nWrite the new parameters over it? The previous "
            f"file is kept as {self.path}.bak. Either way this attempt is reported and "
            "recorded.\n\ny: write over it    n, Enter or Esc: keep it"
        )

    def compose(self) -> ComposeResult:
        with Vertical(id="question"):
            yield Para(self.text())
        yield Footer()

    def action_answer(self, answer: bool) -> None:
        self.dismiss(answer)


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

        def __init__(self, finished: api.Finished | None, error: str = "", status: int = 0) -> None:
            super().__init__()
            self.finished, self.error, self.status = finished, error, status

    def __init__(self) -> None:
        super().__init__()
        self.worker: Worker[None] | None = None
        #: The stages of the identification under way, in order.
        self.stages: tuple[api.Stage, ...] = ()
        #: The result card's lines below what was written.
        self.card: list[Content] = []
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
                yield Static(id="card")
                yield Static(id="figures")
            yield Para(id="detail")
        yield Footer()

    def on_screen_resume(self) -> None:
        if self.worker is not None and self.worker.is_running:
            return
        self.query_one("#journal", Para).body = self._journal_text()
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
        outputs = api.Outputs(out, db=self.session.db, record=self.session.record)
        question = OverwriteQuestion(str(out), self.result.verdict, api.passing_file(out, outputs))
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
        next_s = 0.0
        swarm_start_s: float | None = None

        def step(stage: api.Stage, iteration: int, best_f_mm: float) -> None:
            nonlocal next_s, swarm_start_s
            now_s = time.monotonic()
            left_s = None
            if stage is api.Stage.SWARM:
                swarm_start_s = now_s if swarm_start_s is None else swarm_start_s
                if iteration > 0:
                    per_s = (now_s - swarm_start_s) / iteration
                    left_s = per_s * (session.identify.swarm.iterations - iteration)
            if now_s >= next_s or iteration == 0:
                next_s = now_s + IDENTIFY_REFRESH_S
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
        total = len(result.screening.kept) + len(result.screening.excluded)
        width = min(self.size.width, CARD_COLUMNS) - 4

        def whole(text: str) -> list[Content]:  # wrapped here: a figure kept with its unit
            return [plain(line) for line in wrap(text, width)]

        card = [
            *whole(verdict_head(judged)),
            *(plain(f"  {'ok' if f.passed else 'FAILED'} {f.text()}") for f in judged.figures),
            plain(""),
            *(plain(line) for line in comparison_table(result)),
            plain(""),
            *whole(result.accuracy.headline()),
            plain(f"outlier screening: {len(result.screening.excluded)} of {total} poses excluded"),
            *(plain(line) for line in result.screening.notes()[1:]),
            plain(""),
            plain("parameter changes (identified - nominal, ±1 sigma):"),
            *(
                plain(line)
                for line in parameter_changes(result, self.session.profile.nominal, width)
            ),
        ]
        self.card = card
        self.query_one("#card", Static).update(Content("\n").join(card))
        deviations = TipDeviations.of(self.session.profile.nominal, result.parameters, data)
        pictures = [*histogram_lines(deviations), "", *scatter_lines(deviations)]
        self.query_one("#figures", Static).update(plain("\n".join(pictures)))
        self.query_one("#detail", Para).body = "\n".join(detail(result))
        self.say(judged.line(), "done" if judged.passed else "fail", "")
        self.refresh_bindings()

    @work(thread=True, exclusive=True, exit_on_error=False, name="report")
    def run_finish(self, write_parameters: bool) -> None:
        """The parameter file (unless kept), the report and the record, as calibrate's."""
        assert self.result is not None and self.data is not None
        session = self.session
        journal = read_journal(session.journal_path)
        sha = self.result.identification.data_sha256
        again = session.reidentify or sha in self.recorded
        try:
            outputs = api.check_outputs(  # the technician was asked: a failing result may be
                api.Outputs(  # written
                    session.out_path,
                    db=session.db,
                    record=session.record,
                    simulated=session.source.truth is not None,
                    write_failed=True,
                )
            )
            finished = api.finish(
                self.result,
                self.data,
                session.profile,
                outputs,
                lengths=session.lengths,
                journal_path=session.journal_path,
                encoder_serials=journal.encoder_serials(),
                session=api.session_of(journal, reidentified=again),
                write_parameters=write_parameters,
            )
        except SecondaryOutputError as err:
            self.post_message(self.Written(None, str(err), exit_status.SECONDARY_OUTPUT_FAILED))
            return
        except ArmcalError as err:
            self.post_message(self.Written(None, str(err), exit_status.BAD_INPUT))
            return
        self.recorded.add(sha)
        self.post_message(self.Written(finished))

    def on_calibrate_screen_written(self, message: Written) -> None:
        if self.ticker is not None:
            self.ticker.stop()
        finished = message.finished
        if finished is None:
            self.armcal.status = message.status
            self.say("NOT WRITTEN - why below; r tries again", "fail", message.error)
            self.refresh_bindings()
            return
        passed = finished.verdict is not None and finished.verdict.passed
        self.armcal.status = exit_status.DONE if passed else exit_status.CALIBRATION_FAILED
        self.finished = finished
        self.show_written(finished)

    def show_written(self, finished: api.Finished) -> None:
        """Where everything went, on top of the card."""
        self.query_one(Banner).detail = written_text(finished)
        went = [plain(line) for line in where_it_went(finished, self.next_command(finished))]
        self.query_one("#card", Static).update(Content("\n").join([*went, plain(""), *self.card]))
        self.refresh_bindings()

    def next_command(self, finished: api.Finished) -> str:
        """What to run next: a failed result is calibrated again; a passing one verified at
        seats the fit did not use, with the same encoders and records database (recorded
        linked to this calibration) and the verification's seats and bars, in full."""
        if finished.verdict is not None and not finished.verdict.passed:
            return "capture more poses, more seats or a bar (c), and calibrate again"
        params = finished.parameter_file or finished.kept or self.session.out_path
        command = shlex.join(
            ["armcal", "verify", *self.session.verify_argv, "--params", str(params)]
        )
        if finished.parameter_file is None:  # kept the old file: the card verifies no file
            return command
        return f"press v to verify here ({self.session.verification.text()})\n  or run: {command}"

    def worker_failed(self, text: str) -> None:
        self.say("CANNOT CALIBRATE - why below; c captures more poses, r tries again", "fail", text)
        self.refresh_bindings()

    # --- the journal ------------------------------------------------------------------------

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
        """The journal's poses when every seat has its least (as ``armcal calibrate`` requires);
        else None, and the banner says what to do."""
        self.ready = False
        try:
            journal, machine = self._captured()
        except ArmcalError as err:
            self.say("NOTHING TO CALIBRATE - capture the poses first: press c", "step", str(err))
            return None
        need = self.session.capture.poses_per_seat
        if any(n < need for n in machine.counts().values()):  # a guided capture goes beyond
            counts = ", ".join(f"{s} {n}/{need}" for s, n in machine.counts().items())
            self.say(
                "CAPTURE INCOMPLETE - finish it on the capture screen: press c",
                "step",
                f"capture incomplete ({counts} poses)",
            )
            return None
        self.ready = True
        return journal.pose_data()
