"""Helpers of the Pilot and snapshot tests: sessions, captured journals, bounded waits."""

from __future__ import annotations

import io
import re
import time
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.capture_events import CapturedPose, Stillness
from armcal.acquisition.journal import Journal, SessionPlan
from armcal.api import Source, Tolerances
from armcal.calib.identify import IdentifySettings
from armcal.drivers import EncoderSource, open_source
from armcal.drivers.base import EncoderStatus, FaultEvent, JointScaling, Sample
from armcal.drivers.errors import DriverInitError, EncoderTimeoutError
from armcal.sim_fixtures.arm import Noise, simulate_capture
from armcal.tui.app import ArmcalApp
from armcal.tui.calibrate import CalibrateScreen
from armcal.tui.screens import CaptureScreen, LiveScreen
from armcal.tui.session import Session, new_acquisition
from armcal.tui.verify import VerifyScreen

#: Pilot pauses before a wait gives up: a guard against a hang, not a timing assertion.
MAX_PAUSES = 1200  # 60 s: a report rendered on a loaded machine took over 20 s
PAUSE_S = 0.05
CPR = 1 << 19
#: Driver options of a light load: Pilot's key presses wait for the process to go idle.
LIGHT = {"sdo_timeout_s": 0.2, "sync_rate_hz": 50.0}
#: The terminal sizes every screen test runs at: the smallest supported, and a common one.
SIZES = [(80, 24), (120, 36)]
NOISE = Noise()
#: Tolerances the tests' small simulated captures pass: the predicted worst point's 95 % bound
#: (issue 26) of 40-80 poses in two seats is 33-50 um, over the default 25 um.
PASSING = Tolerances(0.06, 0.06)


async def until(pilot, condition, what: str):
    """Let the app run until ``condition()`` is truthy; returns its value."""
    for _ in range(MAX_PAUSES):
        value = condition()
        if value:
            return value
        await pilot.pause(PAUSE_S)
    pytest.fail(f"never happened: {what}")


def no_encoders() -> EncoderSource:
    """The source of the tests that only identify: nothing is connected."""
    raise DriverInitError("no encoders in this test")


def make_session(
    folder: Path, profile, channel: str | None, *, opener=None, source_name=None, **changes
) -> Session:
    """A session on the simulated nodes at ``channel`` (None: no encoders connected), or on
    ``opener``'s encoders."""

    def on_channel() -> EncoderSource:
        return open_source("can", interface="virtual", channel=channel, counts_per_rev=CPR, **LIGHT)

    opener = opener or (no_encoders if channel is None else on_channel)
    journal = changes.pop("journal_path", folder / "session.json")
    again = changes.pop("reidentify", False)
    capture = changes.get("capture", CaptureSettings())
    fields = {
        "source": Source("can", {}, source_name or f"can {channel}", opener=opener),
        "profile": profile,
        "display_params": profile.nominal,
        "capture": capture,
        # the screens under test, not the decision: a finished journal is theirs to show
        "plan": SessionPlan(Path(journal), "reidentify" if again else "resume"),
        "lengths": (),
        "identify": IdentifySettings(algorithm="lm"),
        "out_path": folder / "params.toml",
    }
    return Session(**(fields | changes))


def captured_journal(
    path: Path, profile, per_seat: int, seats=("A",), noise=NOISE
) -> CaptureSettings:
    """A complete journal of simulated poses (seed 4, the simulator's default noise), as a
    capture would leave it."""
    settings = CaptureSettings(seats=tuple(seats), poses_per_seat=per_seat)
    data = simulate_capture(profile, seats=list(seats), n_per_seat=per_seat, seed=4, noise=noise)
    journal = Journal.create(path, settings, profile.name)
    for k, (reading, seat) in enumerate(zip(data.data.readings_deg, data.data.seats, strict=True)):
        still = Stillness(0.25, 25, (0.0,) * 6, None)
        journal.add_pose(CapturedPose(str(seat), 1000.0 + k, tuple(map(float, reading)), still))
    journal.save()
    return settings


class PuppetSource(EncoderSource):
    """An encoder source whose arm the test moves: every read returns ``angles`` (deg) after
    ``PERIOD_S``, stamped with the wall clock, until ``silent`` names a joint that then does
    not answer. One puppet serves every open (the screens reopen the source)."""

    PERIOD_S = 0.01

    def __init__(self) -> None:
        super().__init__(JointScaling((CPR,) * 6))
        self.angles = np.zeros(6)
        self.silent: int | None = None

    def __call__(self) -> PuppetSource:
        """The session's source factory."""
        return self.open()

    def _open_internal(self) -> None:
        pass

    def _read_internal(self, timeout_s: float) -> Sample:
        time.sleep(self.PERIOD_S)
        joint = self.silent
        if joint is not None:
            time.sleep(min(timeout_s, 0.05))
            message = f"joint {joint} (node {joint}) did not answer"
            raise EncoderTimeoutError(message, joint=joint, node=joint)
        ok = (EncoderStatus.OK,) * 6
        return Sample(time.time(), np.array(self.angles, dtype=float), (0,) * 6, ok)

    def _close_internal(self) -> None:
        pass


class FrozenLive(LiveScreen):
    """No encoder reader: the test shows fixed readings."""

    def start(self) -> None:
        pass


class FrozenCapture(CaptureScreen):
    """A runner to take the keys, never run: the test shows fixed progress."""

    def start(self) -> None:
        self.runner = new_acquisition(self.session, lambda progress, events: None).runner


class FrozenVerify(VerifyScreen):
    """No verification worker: the test shows fixed progress and outcome."""

    def start(self) -> None:
        pass


class FrozenApp(ArmcalApp):
    """The app with screens that show what the test gives them, no workers."""

    SCREENS = {  # noqa: RUF012
        "live": FrozenLive,
        "capture": FrozenCapture,
        "calibrate": CalibrateScreen,
        "verify": FrozenVerify,
    }


def fault(
    kind: str, joint: int | None, message: str, t_s: float, *, incident: int = 1, end_s=None
) -> FaultEvent:
    """An incident's event at ``t_s`` that began then (ended at ``end_s`` if given)."""
    return FaultEvent(t_s, kind, message, joint, joint, incident=incident, end_s=end_s)


def screen_text(app) -> list[str]:
    """The app's screen as the terminal shows it, line by line (dialogs over their screen)."""
    width, height = app.size
    console = Console(width=width, height=height, file=io.StringIO(), record=True)
    console.print(
        app.screen._compositor.render_update(full=True, screen_stack=app._background_screens)
    )
    return console.export_text().splitlines()


#: The box drawing between and around panels: a screen line is read panel by panel.
_BOXES = re.compile(r"[│┃╭╮╰╯─━▊▎▔▁]+")
#: A seat's bar ("A ██░░"): its count goes on the same line.
_BAR = re.compile(r"(?:^|\s)>?\w+ [█░]{3,}( \d+/\d+)?")
#: A wrong plural: one of a counted noun in the plural, or several in the singular.
_ONE_MANY = re.compile(r"(?<![\d.,/])1 (?:poses|faults|incidents|duplicates|fault messages)\b")
_MANY_ONE = re.compile(
    r"(?<![\d.,/])(?:0|[2-9]|\d{2,}) (?:pose|fault|incident|duplicate)(?!\w| message)"
    r"|(?<![\d.,/])(?:0|[2-9]|\d{2,}) fault message(?!\w)"
)
#: A line may not end in these while the next line of its panel goes on with the rest.
_SPLIT_END = re.compile(r"(?:-?\d[\d.]*|\(\d+ %|\w+-\w+|[<>=])$")
_SPLIT_START = re.compile(r"^(?:um|mm|mdeg|deg|%|= |bound\)|poses?\b|< |> )")


def unreadable(lines: list[str]) -> list[str]:
    """What a screen's text does wrong at its size (empty: nothing): a line cut with "…", a
    seat bar without its count on the same line, a figure split from its unit or a bar from its
    length across lines, a wrong plural."""
    wrong = []
    panels = [[p.strip() for p in _BOXES.split(line)] for line in lines]
    for k, line in enumerate(lines):
        if "…" in line:
            wrong.append(f"cut: {line!r}")
        if any(bar.group(1) is None for bar in _BAR.finditer(line)):
            wrong.append(f"bar without its count: {line!r}")
        for plural in (*_ONE_MANY.finditer(line), *_MANY_ONE.finditer(line)):
            wrong.append(f"plural: {plural.group(0)!r} in {line!r}")
        if k + 1 < len(lines) and len(panels[k]) == len(panels[k + 1]):
            for here, after in zip(panels[k], panels[k + 1], strict=True):
                if here and after and _SPLIT_END.search(here) and _SPLIT_START.search(after):
                    wrong.append(f"split: {here!r} / {after!r}")
    return wrong
