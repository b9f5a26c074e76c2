"""The app: declares its screens, keys and styles; the screens own the workflows."""

from __future__ import annotations

from typing import ClassVar

from textual.app import App
from textual.binding import Binding, BindingType

from tui.screens import CalibrateScreen, CaptureScreen, LiveScreen
from tui.session import EncoderOwner, Session


class ArmcalApp(App[None]):
    """Live encoders (l), pose capture (c), calibration (i); q quits."""

    CSS_PATH = "armcal.tcss"
    TITLE = "armcal"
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

    def on_mount(self) -> None:
        self.push_screen("live")
