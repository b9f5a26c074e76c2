"""The app: declares its screens, keys and styles; the screens own the workflows."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from textual.app import App
from textual.binding import Binding, BindingType

from armcal.base import exit_status
from armcal.base.errors import NoAnswerError
from armcal.tui.calibrate import CalibrateScreen
from armcal.tui.screens import CaptureScreen, LiveScreen
from armcal.tui.session import EncoderOwner, Session


class ArmcalApp(App[None]):
    """Live encoders (l), pose capture (c), calibration (i); q quits."""

    #: Absolute, so that subclasses elsewhere (the snapshot tests') find it too.
    CSS_PATH = Path(__file__).with_name("armcal.tcss")
    TITLE = "armcal"
    #: The footer is for the keys of the job; there is no command palette.
    ENABLE_COMMAND_PALETTE = False
    #: A ``-huge`` screen puts the result card and its pictures side by side (armcal.tcss).
    HORIZONTAL_BREAKPOINTS = [(0, "-normal"), (160, "-huge")]  # noqa: RUF012 - Textual's
    SCREENS: ClassVar = {"live": LiveScreen, "capture": CaptureScreen, "calibrate": CalibrateScreen}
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

    def never_answered(self, err: NoAnswerError) -> None:
        """End the app: the encoders never answered (``armcal tui`` then exits 3 with the
        message; retrying for ever would leave the technician looking at a dead screen)."""
        self.no_answer = err
        self.exit(return_code=exit_status.NO_HARDWARE)

    def on_mount(self) -> None:
        self.push_screen("live")

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """The key of the screen already shown is not offered."""
        if action == "switch_screen" and parameters:
            shown = self.SCREENS.get(str(parameters[0]))
            return not (isinstance(shown, type) and isinstance(self.screen, shown))
        return True
