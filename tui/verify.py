"""The verification screen: after a passing calibration, ``armcal verify``'s check on the same
screen (:func:`armcal.api.verify`: the technician seats the probe in each verification seat, the
poses are judged against the tolerances, reported and recorded linked to the calibration).

Room is left for other verification sequences (an ISO 10360-12 one is another command's): the
screen runs one :class:`~armcal.tui.session.VerifyPlan`, the seats and bars of today's check.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.message import Message
from textual.widgets import Footer
from textual.worker import Worker, get_current_worker

from armcal import api
from armcal.acquisition.capture import CaptureState, Progress
from armcal.acquisition.capture_events import CaptureEvent
from armcal.acquisition.runner import AcquisitionRunner
from armcal.acquisition.verification import outcome_lines
from armcal.base import exit_status
from armcal.base.errors import ArmcalError, Cancelled, SecondaryOutputError
from armcal.tui.banner import capture_banner
from armcal.tui.screens import ArmScreen
from armcal.tui.widgets import Banner, Para, RecentEvents, SeatBars


class VerifyScreen(ArmScreen):
    """Capture the verification seats and judge the written parameter file there, as
    ``armcal verify`` does; Enter confirms the probe is seated (manual seat change)."""

    BINDINGS: ClassVar[list[BindingType]] = [Binding("enter", "confirm_seat", "Seated")]
    STATEFUL = ("confirm_seat",)

    class Update(Message):
        def __init__(self, progress: Progress, events: Sequence[CaptureEvent]) -> None:
            super().__init__()
            self.progress, self.events = progress, tuple(events)

    class Ended(Message):
        """The verification's lines and exit status, its verdict line, or why it was not
        done."""

        def __init__(
            self, lines: Sequence[str], status: int, verdict: str = "", error: str = ""
        ) -> None:
            super().__init__()
            self.lines, self.status = tuple(lines), status
            self.verdict, self.error = verdict, error

    def __init__(self) -> None:
        super().__init__()
        self.runner: AcquisitionRunner | None = None
        self.worker: Worker[None] | None = None
        self.progress: Progress | None = None

    def compose(self) -> ComposeResult:
        plan = self.session.verification
        yield Banner()
        yield Para(
            f"verify {self.session.out_path}: {plan.text()}; tolerances "
            f"{1000 * self.session.tolerances.point_mm:g}/"
            f"{1000 * self.session.tolerances.length_mm:g} um (point/length)",
            id="settings",
        )
        yield SeatBars()
        yield Para(id="card")
        yield RecentEvents("latest events")
        yield Footer()

    def on_screen_resume(self) -> None:
        if self.worker is None or not self.worker.is_running:
            self.say("Starting the verification...", "step", "")
            self.start()

    def start(self) -> None:
        """Start the verification (a method, so a test can show fixed progress instead)."""
        self.worker = self.run_verify()

    def on_screen_suspend(self) -> None:
        if not self.covered():
            self.workers.cancel_node(self)

    def resume_text(self) -> str:
        """What quitting mid-verification keeps (the quit question)."""
        return (
            "Stop the verification and quit?\nIts journal keeps the poses captured so far; "
            "nothing is judged or recorded.\n\ny or q: stop and quit (exit 130)    n or Esc: go on"
        )

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "confirm_seat":
            return self.progress is not None and self.progress.state is CaptureState.WAIT_SEAT
        return True

    def action_confirm_seat(self) -> None:
        if self.runner is not None:
            self.runner.confirm_seat()

    @work(thread=True, exclusive=True, exit_on_error=False, name="verification")
    def run_verify(self) -> None:
        worker = get_current_worker()
        session, plan = self.session, self.session.verification

        def keep(runner: AcquisitionRunner) -> None:
            self.runner = runner

        def progress(snapshot: Progress, events: Sequence[CaptureEvent]) -> None:
            self.post_message(self.Update(snapshot, events))

        outputs = api.Outputs(
            session.out_path,
            db=session.db,
            record=session.record,
            simulated=session.source.truth is not None,
        )
        with self.armcal.encoders.hold(worker.cancelled_event) as held:
            if not held:
                return
            try:
                done = api.verify(
                    session.out_path,
                    session.profile,
                    source=session.source,
                    capture=plan.capture,
                    lengths=plan.lengths,
                    tolerances=session.tolerances,
                    outputs=api.check_outputs(outputs),
                    job=api.JobContext(
                        cancel=worker.cancelled_event, listeners=(progress,), controls=keep
                    ),
                    # each verification from the card is a session of its own
                    journal_path=api.plan_session(
                        api.default_verify_journal(session.out_path),
                        plan.capture,
                        session.profile,
                        new_session=True,
                        verification=True,
                    ),
                )
            except Cancelled:
                return
            except SecondaryOutputError as err:
                self.post_message(
                    self.Ended((), exit_status.SECONDARY_OUTPUT_FAILED, error=str(err))
                )
                return
            except ArmcalError as err:
                self.post_message(self.Ended((), exit_status.BAD_INPUT, error=str(err)))
                return
        status = exit_status.DONE if done.passed else exit_status.VERIFICATION_FAILED
        said = outcome_lines(done.outcome)
        self.post_message(self.Ended([*said, *done.finished.lines()], status, said[-1]))

    def on_verify_screen_update(self, message: Update) -> None:
        progress = self.progress = message.progress
        self.query_one(RecentEvents).add([e.message for e in message.events])
        if progress.state is CaptureState.DONE:  # armcal verify's verdict comes next
            self.say("Judging the verification: writing its report and record...", "running")
        else:
            self.say(*capture_banner(progress, self.session.verification.capture, None))
        bars = self.query_one(SeatBars)
        bars.seat, bars.counts = progress.seat, progress.counts
        bars.poses_per_seat = progress.poses_per_seat
        self.refresh_keys()

    def on_verify_screen_ended(self, message: Ended) -> None:
        self.runner, self.progress = None, None
        self.armcal.status = message.status
        if message.error:
            self.say("VERIFICATION NOT DONE - why below", "fail", message.error)
        else:
            passed = message.status == exit_status.DONE
            word, kind = ("PASSED", "done") if passed else ("FAILED", "fail")
            self.say(
                f"VERIFICATION {word} - q quits; i shows the calibration", kind, message.verdict
            )
            self.query_one("#card", Para).body = "\n".join(message.lines)
        self.refresh_bindings()
