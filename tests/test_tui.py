"""The TUI driven by Pilot against simulated CAN encoders on python-can's ``virtual`` bus."""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
from encoder_helpers import fresh_channel, no_leaks  # noqa: F401 - autouse
from textual.app import App
from tui_helpers import until

from acquisition.capture import CapturedPose, CaptureSettings, Stillness
from acquisition.journal import Journal
from calib.identify import IdentifySettings
from calib.paramfile import read_parameter_file
from calib.swarm import SwarmSettings
from drivers import EncoderSource, open_source
from drivers.errors import DriverInitError
from sim_fixtures.arm import NO_NOISE, simulate_capture
from sim_fixtures.can_encoders import SimCanEncoders
from sim_fixtures.motion import multi_seat_motion
from tui.app import ArmcalApp
from tui.screens import CalibrateScreen, CaptureScreen, LiveScreen
from tui.session import Session
from tui.widgets import (
    CaptureProgress,
    FaultPanel,
    IdentifyProgress,
    JointAngles,
    Prompt,
    RecentEvents,
)

CPR = 1 << 19
#: One count of the simulated encoders (deg).
RESOLUTION_DEG = 360.0 / CPR
#: Driver options of a light load: Pilot's key presses wait for the process to go idle.
LIGHT = {"sdo_timeout_s": 0.2, "sync_rate_hz": 50.0}
POSE_DEG = np.array([10.0, -20.0, 30.0, -40.0, 50.0, -60.0])


def no_encoders() -> EncoderSource:
    """The source of the tests that only identify: nothing is connected."""
    raise DriverInitError("no encoders in this test")


def make_session(tmp_path: Path, profile, channel: str | None, **changes) -> Session:
    """A session on the simulated nodes at ``channel`` (None: no encoders connected)."""

    def on_channel() -> EncoderSource:
        return open_source("can", interface="virtual", channel=channel, counts_per_rev=CPR, **LIGHT)

    fields = {
        "open_source": no_encoders if channel is None else on_channel,
        "source_name": f"can {channel}",
        "profile": profile,
        "display_params": profile.nominal,
        "capture": CaptureSettings(),
        "journal_path": tmp_path / "session.json",
        "lengths": (),
        "identify": IdentifySettings(algorithm="lm"),
        "out_path": tmp_path / "params.toml",
    }
    return Session(**(fields | changes))


@contextlib.contextmanager
def encoders(motion, **options):
    """Simulated nodes on a fresh virtual channel: yields (simulator, channel)."""
    channel = fresh_channel()
    with SimCanEncoders(motion, channel=channel, counts_per_rev=CPR, **options) as sim:
        yield sim, channel


async def test_live_screen_shows_the_angles_and_a_silenced_encoder(tmp_path, profile):
    with encoders(lambda t_s: POSE_DEG) as (sim, channel):
        app = ArmcalApp(make_session(tmp_path, profile, channel))
        async with app.run_test() as pilot:
            assert isinstance(app.screen, LiveScreen)
            angles = app.screen.query_one(JointAngles)
            shown = await until(pilot, lambda: angles.angles_deg, "angles shown")
            assert np.abs(np.array(shown) - POSE_DEG).max() <= RESOLUTION_DEG
            await until(pilot, lambda: angles.status == ("OK",) * 6, "all OK")
            assert str(angles.render()).startswith("J1    10.000")
            faults = app.screen.query_one(FaultPanel)
            sim.silence(4)
            await until(pilot, lambda: angles.status[3] == "FAULT", "joint 4 flagged")
            assert faults.counts.get("silent", 0) >= 1
            assert "joint 4" in faults.last and faults.has_class("-active")
            assert angles.has_class("-fault")
            sim.silence(4, False)
            await until(pilot, lambda: angles.status[3] in ("OK", "RECOVERED"), "recovery")
            await until(pilot, lambda: not faults.active, "faults cleared")
            assert sum(faults.counts.values()) >= 1  # still counted


async def test_keys_move_between_screens(tmp_path, profile):
    with encoders(lambda t_s: POSE_DEG) as (_, channel):
        app = ArmcalApp(make_session(tmp_path, profile, channel))
        async with app.run_test() as pilot:
            for key, screen in (("c", CaptureScreen), ("i", CalibrateScreen), ("l", LiveScreen)):
                await pilot.press(key)
                await until(pilot, lambda s=screen: isinstance(app.screen, s), screen.__name__)
            journal = app.get_screen("calibrate").query_one("#journal")
            assert "session.json" in str(journal.render())


async def test_capture_screen_captures_the_simulated_operators_poses(tmp_path, profile):
    settings = CaptureSettings(seats=("A",), poses_per_seat=3, hold_s=0.1)  # manual seat
    motion, _ = multi_seat_motion(
        ("A",), profile=profile, keyframes=5, move_s=0.1, hold_s=0.25, transit_s=0.3
    )
    with encoders(motion) as (sim, channel):
        app = ArmcalApp(make_session(tmp_path, profile, channel, capture=settings))
        async with app.run_test() as pilot:
            await pilot.press("c")
            screen = await until(
                pilot, lambda: isinstance(app.screen, CaptureScreen) and app.screen, "capture"
            )
            prompt = screen.query_one(Prompt)
            await until(pilot, lambda: "then confirm" in prompt.message, "seat prompt")
            counts = screen.query_one(CaptureProgress)
            assert counts.state == "wait seat"
            sim.silence(4)  # while the probe is being seated: shown, counted, and then gone
            angles, faults = screen.query_one(JointAngles), screen.query_one(FaultPanel)
            await until(pilot, lambda: angles.status[3] == "FAULT", "joint 4 flagged")
            assert faults.counts.get("silent", 0) >= 1 and "joint 4" in faults.last
            sim.silence(4, False)
            await until(pilot, lambda: angles.status == ("OK",) * 6, "joint 4 back")
            await pilot.press("enter")
            await until(pilot, lambda: counts.state == "done", "every pose captured")
            assert counts.counts == {"A": 3}
            await until(pilot, lambda: "press i to calibrate" in prompt.message, "end prompt")
            log = "\n".join(screen.query_one(RecentEvents).lines)
            assert "captured 3/3 in seat A" in log and "hold still" in log
    journal = Journal.open(tmp_path / "session.json", settings, profile.name, "test")
    assert len(journal.poses) == 3


def captured_journal(tmp_path: Path, profile, per_seat: int) -> CaptureSettings:
    """A complete journal of simulated poses in seat A, as a capture would leave it."""
    settings = CaptureSettings(seats=("A",), poses_per_seat=per_seat)
    data = simulate_capture(profile, cones=["A"], n_per_cone=per_seat, seed=4, noise=NO_NOISE).data
    journal = Journal.create(tmp_path / "session.json", settings, profile.name)
    for k, reading in enumerate(data.readings_deg):
        still = Stillness(0.25, 25, (0.0,) * 6, None)
        journal.add_pose(CapturedPose("A", 1000.0 + k, tuple(map(float, reading)), still))
    journal.save()
    return settings


async def run_identification(pilot) -> CalibrateScreen:
    """Go to the calibrate screen and press r there."""
    await pilot.press("i")
    screen = await until(
        pilot, lambda: isinstance(pilot.app.screen, CalibrateScreen) and pilot.app.screen, "screen"
    )
    await pilot.press("r")
    return screen


async def test_identification_runs_writes_the_file_and_can_be_cancelled(tmp_path, profile):
    settings = captured_journal(tmp_path, profile, 60)
    slow = IdentifySettings(algorithm="mcso", swarm=SwarmSettings(iterations=1_000_000))
    session = make_session(tmp_path, profile, None, capture=settings, identify=slow)
    app = ArmcalApp(session)
    async with app.run_test() as pilot:
        screen = await run_identification(pilot)
        progress = screen.query_one(IdentifyProgress)
        await until(pilot, lambda: progress.iteration > 0, "swarm iterations reported")
        assert progress.state == "running" and progress.best_f_mm is not None
        assert screen.query_one("#history").data  # the best F so far, as a sparkline
        await pilot.pause()
        assert "█" in pilot.app.export_screenshot()  # drawn: the first (largest) F is a full bar
        await pilot.press("x")
        await until(pilot, lambda: progress.state == "cancelled", "cancelled")
        assert not session.out_path.exists()
    quick = make_session(tmp_path, profile, None, capture=settings)
    async with ArmcalApp(quick).run_test() as pilot:
        screen = await run_identification(pilot)
        progress = screen.query_one(IdentifyProgress)
        await until(pilot, lambda: progress.state in ("done", "failed"), "identification ends")
        report = str(screen.query_one("#report").render())
        assert progress.state == "done", report
        assert f"wrote {quick.out_path}" in report
    written = read_parameter_file(quick.out_path)
    assert written.identification["pose_count"] == 60


async def test_an_incomplete_capture_is_not_identified(tmp_path, profile):
    settings = captured_journal(tmp_path, profile, 5)
    more = CaptureSettings(seats=("A",), poses_per_seat=10)
    session = make_session(tmp_path, profile, None, capture=more)
    async with ArmcalApp(session).run_test() as pilot:
        report = (await run_identification(pilot)).query_one("#report")
        await until(pilot, lambda: "capture incomplete" in str(report.render()), "refusal")
        assert "A 5 of 10" in str(report.render())
    assert not session.out_path.exists() and settings.poses_per_seat == 5


async def test_encoders_that_cannot_be_opened_are_a_fault_not_a_crash(tmp_path, profile):
    async with ArmcalApp(make_session(tmp_path, profile, None)).run_test() as pilot:
        for key in ("l", "c"):
            await pilot.press(key)
            faults = await until(
                pilot, lambda: pilot.app.screen.query(FaultPanel).first(), "fault panel"
            )
            await until(pilot, lambda f=faults: "no encoders" in f.last, f"fault shown ({key})")
            await until(pilot, lambda f=faults: f.counts.get("open", 0) == 1, "one incident")


async def test_driver_messages_show_as_they_are_not_as_markup():
    class Panel(App[None]):
        def compose(self):
            yield FaultPanel()
            yield RecentEvents()

    async with Panel().run_test() as pilot:
        panel, recent = pilot.app.query_one(FaultPanel), pilot.app.query_one(RecentEvents)
        panel.last = "joint 2 (node 2): bad frame [crc]"
        recent.add(["fault: answer after SYNC 7 [/late]"])
        await pilot.pause()
        assert str(panel.render()).endswith("last: joint 2 (node 2): bad frame [crc]")
        assert str(recent.render()) == "fault: answer after SYNC 7 [/late]"


async def test_a_digit_says_which_seat_the_probe_is_in(tmp_path, profile):
    settings = CaptureSettings(seats=("A", "B"), poses_per_seat=2)
    with encoders(lambda t_s: POSE_DEG) as (_, channel):
        app = ArmcalApp(make_session(tmp_path, profile, channel, capture=settings))
        async with app.run_test() as pilot:
            await pilot.press("c")
            screen = await until(
                pilot, lambda: isinstance(app.screen, CaptureScreen) and app.screen, "capture"
            )
            prompt, counts = screen.query_one(Prompt), screen.query_one(CaptureProgress)
            await until(pilot, lambda: "seat the probe in A" in prompt.message, "seat A prompt")
            await pilot.press("2")
            recent = screen.query_one(RecentEvents)
            await until(pilot, lambda: any(e.startswith("seat B: ") for e in recent.lines), "B")
            assert counts.seat == "B" and counts.state != "wait seat"
