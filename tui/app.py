"""The app: declares its screens, keys and styles; the screens own the workflows."""

from __future__ import annotations

import asyncio
import signal
from pathlib import Path
from typing import ClassVar

from textual.app import App
from textual.binding import Binding, BindingType

from armcal.base import exit_status
from armcal.base.errors import NoAnswerError
from armcal.tui.calibrate import CalibrateScreen
from armcal.tui.screens import CaptureScreen, LiveScreen, QuitQuestion
from armcal.tui.session import EncoderOwner, Session
from armcal.tui.verify import VerifyScreen

#: The signals that end the app as the command line's Ctrl-C does (the journal saved), and the
#: exit status of each (armcal.base.exit_status): a closed terminal (SIGHUP) is the commonest.
ENDING_SIGNALS = {
    signal.SIGINT: exit_status.INTERRUPTED,
    signal.SIGHUP: exit_status.HUNG_UP,
    signal.SIGTERM: exit_status.TERMINATED,
}


class ArmcalApp(App[None]):
    """Live encoders (l), pose capture (c), calibration (i); q quits."""

    #: Absolute, so that subclasses elsewhere (the snapshot tests') find it too.
    CSS_PATH = Path(__file__).with_name("armcal.tcss")
    TITLE = "armcal"
    #: The footer is for the keys of the job; there is no command palette.
    ENABLE_COMMAND_PALETTE = False
    #: A ``-huge`` screen puts the result card and its pictures side by side (armcal.tcss).
    HORIZONTAL_BREAKPOINTS = [(0, "-normal"), (160, "-huge")]  # noqa: RUF012 - Textual's
    SCREENS: ClassVar = {
        "live": LiveScreen,
        "capture": CaptureScreen,
        "calibrate": CalibrateScreen,
        "verify": VerifyScreen,  # offered by the result card (v), not by a key of its own
    }
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("l", "switch_screen('live')", "Live"),
        Binding("c", "switch_screen('capture')", "Capture"),
        Binding("i", "switch_screen('calibrate')", "Calibrate"),
        Binding("q", "quit", "Quit"),
    ]

    def __init__(self, session: Session) -> None:
        super().__init__()
        self.session = session
        #: Only one screen's worker has the encoders open at a time.
        self.encoders = EncoderOwner()
        #: Why the app ended on its own: the hardware never answered (the command's exit 3).
        self.no_answer: NoAnswerError | None = None
        #: The exit status of the latest finished job (a calibration's verdict, ...): what ``q``
        #: leaves with.
        self.status = exit_status.DONE

    def never_answered(self, err: NoAnswerError) -> None:
        """End the app: the encoders never answered (``armcal tui`` then exits 3 with the
        message; retrying for ever would leave the technician looking at a dead screen)."""
        self.no_answer = err
        self.exit(return_code=exit_status.NO_HARDWARE)

    def on_mount(self) -> None:
        loop = asyncio.get_running_loop()
        for sig, status in ENDING_SIGNALS.items():
            loop.add_signal_handler(sig, self.interrupt, status)
        self.push_screen("live")

    def on_unmount(self) -> None:
        loop = asyncio.get_running_loop()
        for sig in ENDING_SIGNALS:
            loop.remove_signal_handler(sig)

    def interrupt(self, status: int = exit_status.INTERRUPTED) -> None:
        """End now as a signal ends a command: the workers are cancelled (the capture's runner
        saves the journal and closes the encoders) and ``armcal tui`` exits ``status``."""
        self.exit(return_code=status)

    def action_help_quit(self) -> None:
        """Ctrl-C, a key in the terminal's raw mode: the command line's Ctrl-C (exit 130), not
        Textual's "press ctrl+q" notice."""
        self.interrupt()

    async def action_quit(self) -> None:
        """``q``: mid-capture, ask once (the journal is kept, the capture resumes on the next
        run; exit 130); else leave with the status of the latest finished job."""
        capture = next((s for s in self.screen_stack if isinstance(s, CaptureScreen)), None)
        verify = next((s for s in self.screen_stack if isinstance(s, VerifyScreen)), None)
        if verify is not None and verify.runner is not None:
            self.push_screen(QuitQuestion(verify.resume_text()), self._quit_answered)
            return
        if capture is None or not capture.capturing():
            self.exit(return_code=self.status)
            return
        if isinstance(self.screen, QuitQuestion):
            return

        self.push_screen(QuitQuestion(capture.resume_text()), self._quit_answered)

    def _quit_answered(self, yes: bool | None) -> None:
        """y: stop and leave with 130; but a capture that finished while the question was
        open was no interruption: the finished job's status then."""
        if not yes:
            return
        busy = any(
            (isinstance(s, CaptureScreen) and s.capturing())
            or (isinstance(s, VerifyScreen) and s.runner is not None)
            for s in self.screen_stack
        )
        if busy:
            self.interrupt()
        else:
            self.exit(return_code=self.status)

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """The key of the screen already shown is not offered."""
        if action == "switch_screen" and parameters:
            shown = self.SCREENS.get(str(parameters[0]))
            return not (isinstance(shown, type) and isinstance(self.screen, shown))
        return True
