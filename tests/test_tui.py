"""The TUI driven by Pilot: a puppet encoder source the test moves (fast, no timing) for the
workflow, simulated CAN nodes on python-can's ``virtual`` bus for the live screen; each screen
test runs at 80x24 and 120x36."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import signal
from types import SimpleNamespace

import numpy as np
import pytest
from capture_helpers import seats_fixture, visits  # noqa: F401 - fixture
from encoder_helpers import fresh_channel, no_leaks  # noqa: F401 - autouse
from textual.app import App
from tui_helpers import (
    CPR,
    LIGHT,
    PASSING,
    SIZES,
    FrozenApp,
    PuppetSource,
    captured_journal,
    fault,
    make_session,
    until,
)

from armcal import api
from armcal.acquisition.capture import CaptureMachine, CaptureSettings, CaptureState, Progress
from armcal.acquisition.capture_events import CaptureEvent, EventKind
from armcal.acquisition.guidance import Update
from armcal.acquisition.journal import read_journal
from armcal.acquisition.runner import RunResult
from armcal.api import Tolerances
from armcal.calib.forecast import Forecast, PosesNeeded
from armcal.calib.identify import IdentifySettings
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.swarm import SwarmSettings
from armcal.drivers import open_source
from armcal.drivers.errors import DriverInitError, EncoderTimeoutError
from armcal.sim_fixtures.arm import NO_NOISE, simulate_capture
from armcal.sim_fixtures.can_encoders import SimCanEncoders
from armcal.tui.app import ArmcalApp
from armcal.tui.calibrate import CalibrateScreen
from armcal.tui.overwrite import OverwriteQuestion
from armcal.tui.screens import CaptureScreen, CaptureView, FaultLog, LiveScreen, QuitQuestion
from armcal.tui.session import VerifyPlan
from armcal.tui.verify import VerifyScreen
from armcal.tui.widgets import (
    Banner,
    Coverage,
    FaultPanel,
    GuidedForecast,
    IdentifyStages,
    JointAngles,
    Para,
    RecentEvents,
    SeatBars,
)

#: One count of the simulated encoders (deg).
RESOLUTION_DEG = 360.0 / CPR
POSE_DEG = np.array([10.0, -20.0, 30.0, -40.0, 50.0, -60.0])
#: The wall-clock instant of the fixed data (s since the epoch).
T_S = 1_797_000_000.0


@contextlib.contextmanager
def encoders(motion, **options):
    """Simulated nodes on a fresh virtual channel: yields (simulator, channel)."""
    channel = fresh_channel()
    with SimCanEncoders(motion, channel=channel, counts_per_rev=CPR, **options) as sim:
        yield sim, channel


def footer_keys(app: App) -> set[str]:
    """The keys the footer offers now (shown and enabled)."""
    return {
        b.binding.key for b in app.screen.active_bindings.values() if b.binding.show and b.enabled
    }


@contextlib.asynccontextmanager
async def puppet_capture(tmp_path, profile, settings, seats, size):
    """The app on a puppet source, its arm at seat A's first pose, on the capture screen:
    yields (pilot, capture screen, puppet)."""
    puppet = PuppetSource()
    puppet.angles = seats["A"][0]
    app = ArmcalApp(make_session(tmp_path, profile, None, capture=settings, opener=puppet))
    async with app.run_test(size=size) as pilot:
        await pilot.press("c")
        yield pilot, await screen_of(pilot, CaptureScreen), puppet


async def screen_of(pilot, kind):
    return await until(
        pilot, lambda: isinstance(pilot.app.screen, kind) and pilot.app.screen, kind.__name__
    )


async def question_text(pilot, kind=OverwriteQuestion) -> str:
    """A question's text, once it is drawn (a screen is current before its widgets are
    mounted)."""
    question = await screen_of(pilot, kind)
    await until(pilot, lambda: len(question.query(Para)), "the question drawn")
    return question.query_one(Para).body


def silences_of_joint_4(screen) -> list:
    """The screen's incidents of joint 4 being silent (a loaded host may add others')."""
    return [e for e in screen.incidents.by_number.values() if e.joint == 4 and e.kind == "silent"]


async def test_live_screen_shows_the_angles_and_a_silenced_encoder_as_stale(tmp_path, profile):
    with encoders(lambda t_s: POSE_DEG) as (sim, channel):

        def resolution_by_sdo():  # as --simulate opens them: a reopen asks node 4 by SDO too
            return open_source("can", interface="virtual", channel=channel, **LIGHT)

        app = ArmcalApp(make_session(tmp_path, profile, channel, opener=resolution_by_sdo))
        async with app.run_test(size=SIZES[0]) as pilot:
            screen = await screen_of(pilot, LiveScreen)
            angles, banner = screen.query_one(JointAngles), screen.query_one(Banner)
            shown = await until(pilot, lambda: angles.angles_deg, "angles shown")
            assert np.abs(np.array(shown) - POSE_DEG).max() <= RESOLUTION_DEG
            await until(pilot, lambda: angles.status == ("OK",) * 6, "all OK")
            # the arm stands still: each joint has swept nothing yet
            assert re.match(r"J1 +(9\.99|10\.00)\d\d deg  OK +0 deg swept\n", str(angles.render()))
            assert banner.action.startswith("Live - move each joint")
            logged = {"f"} if screen.fault_log else set()  # a loaded host may have shown one
            assert footer_keys(app) == {"c", "i", "q"} | logged  # l is the screen shown
            faults = screen.query_one(FaultPanel)
            sim.silence(4)
            await until(pilot, lambda: angles.status[3] == "FAULT", "joint 4 flagged")
            row = str(angles.render()).splitlines()[3]
            stale = r"J4 +-(39\.99|40\.00)\d\d deg  FAULT stale +0 deg swept"
            assert angles.stale and re.fullmatch(stale, row)
            joint4 = "FAULT - joint 4 not answering; its angle is stale"
            await until(pilot, lambda: banner.action == joint4, "joint 4 in the banner")
            assert "J4 silent, ongoing" in faults.lines and faults.has_class("-active")
            assert any("joint 4" in m for m in screen.fault_log)
            # 6 s: the reader gives the source up and reopens it while joint 4 is still silent
            await pilot.pause(6.0)
            sim.silence(4, False)
            await until(pilot, lambda: not angles.stale, "fresh angles")
            await until(pilot, lambda: not faults.active, "faults cleared")
            recovered = r"J4 silent \d+\.\d s, recovered"
            assert any(re.fullmatch(recovered, line) for line in faults.lines)
            # one incident, however many SYNCs, reads and reopens it spans (issue 22)
            assert len(silences_of_joint_4(screen)) == 1


@pytest.mark.parametrize("size", SIZES)
async def test_manual_seat_change_waits_for_enter_and_undo_takes_a_pose_back(
    tmp_path, profile, seats, size
):
    settings = CaptureSettings(seats=("A", "B"), poses_per_seat=3, hold_s=0.1)  # manual
    async with puppet_capture(tmp_path, profile, settings, seats, size) as (pilot, screen, puppet):
        app = pilot.app
        banner, bars = screen.query_one(Banner), screen.query_one(SeatBars)
        coverage = screen.query_one(Coverage)
        step_a = "Step 1 of 2 - put the probe in seat A, then press Enter"
        await until(pilot, lambda: banner.action == step_a, "seat A prompt")
        assert footer_keys(app) == {"enter", "n", "l", "i", "q"}  # nothing to undo yet
        await pilot.press("enter")
        await until(pilot, lambda: banner.action.startswith("Step 1 of 2 - seat A: "), "moving")
        for k, pose in enumerate(seats["A"][:3]):
            puppet.angles = pose
            await until(pilot, lambda k=k: bars.counts.get("A") == k + 1, "pose captured")
            if k == 1:  # each joint's arc over seat A's two poses
                await until(pilot, lambda: coverage.covered_deg is not None, "coverage")
                span = np.abs(seats["A"][1] - seats["A"][0])
                expected = np.minimum(span, 360 - span)
                np.testing.assert_allclose(coverage.covered_deg, expected, atol=1e-6)
        step_b = "Step 2 of 2 - put the probe in seat B, then press Enter"
        await until(pilot, lambda: banner.action == step_b, "seat B prompt")
        assert bars.counts == {"A": 3, "B": 0} and "u" in footer_keys(app)
        await pilot.press("u")  # the last pose of A was bad: back to A, which waits for Enter
        await until(pilot, lambda: banner.action == step_a, "back in seat A")
        assert bars.counts == {"A": 2, "B": 0}
        assert "pose undone: seat A back to 2/3" in screen.query_one(RecentEvents).lines
        await pilot.press("2")  # seat B chosen: nothing recorded until Enter
        await until(pilot, lambda: banner.action == step_b, "B chosen")
        puppet.angles = seats["A"][3]  # still in A while the probe is on its way
        await pilot.pause(0.3)
        assert bars.counts == {"A": 2, "B": 0}
        await pilot.press("enter")
        await until(pilot, lambda: banner.action.startswith("Step 2 of 2 - seat B: "), "B")
    journal = read_journal(tmp_path / "session.json")
    assert len(journal.poses) == 2 and len(journal.undone) == 1


@pytest.mark.parametrize("size", SIZES)
async def test_a_silent_joint_pauses_the_capture_and_its_angle_shows_stale(
    tmp_path, profile, seats, size
):
    settings = CaptureSettings(seats=("A",), poses_per_seat=2, hold_s=0.1, auto_seat=True)
    async with puppet_capture(tmp_path, profile, settings, seats, size) as (pilot, screen, puppet):
        app = pilot.app
        banner, angles = screen.query_one(Banner), screen.query_one(JointAngles)
        await until(pilot, lambda: banner.action.startswith("Step 1 of 1 - seat A"), "capturing")
        assert "enter" not in footer_keys(app)  # auto seat change: Enter does nothing
        puppet.silent = 4
        paused = "PAUSED - joint 4 not answering; hold still"
        await until(pilot, lambda: banner.action == paused, "paused")
        assert angles.status[3] == "FAULT" and angles.stale
        assert "J4" in str(angles.render()).splitlines()[3] and "stale" in str(angles.render())
        runner = screen.runner
        await pilot.press("f")  # the fault log over the capture: the capture goes on
        log = await screen_of(pilot, FaultLog)
        assert "joint 4 (node 4) did not answer" in str(log.query_one("Static").render())
        assert footer_keys(app) == {"escape"}  # no switching screens under a dialog
        await pilot.press("escape")
        await screen_of(pilot, CaptureScreen)
        assert screen.runner is runner
        puppet.silent = None
        await until(pilot, lambda: banner.action.startswith("Step 1 of 1"), "going on")
        assert not angles.stale
        await until(pilot, lambda: angles.status == ("OK",) * 6, "joint 4 back")


class SilentAtReopen(PuppetSource):
    """A puppet whose silent joint does not answer the SDO reads of an open either, as a
    reopened CAN source meets a silent node."""

    def _open_internal(self) -> None:
        joint = self.silent
        if joint is not None:
            message = f"joint {joint} (node {joint}) did not answer the SDO read of 0x6001"
            raise EncoderTimeoutError(message, joint=joint, node=joint)


async def test_a_6_s_silence_is_one_incident_on_the_capture_screen_and_in_the_journal(
    tmp_path, profile, seats
):
    """Issue 22: joint 4 silent for 6 s; the runner gives the source up after 3 s and its
    reopens fail on joint 4 too. One incident on the capture screen and in the journal (the
    old runner made the failed reopen a second one: "silent 2")."""
    settings = CaptureSettings(seats=("A",), poses_per_seat=2, hold_s=0.1, auto_seat=True)
    puppet = SilentAtReopen()
    puppet.angles = seats["A"][0]
    app = ArmcalApp(make_session(tmp_path, profile, None, capture=settings, opener=puppet))
    async with app.run_test(size=SIZES[0]) as pilot:
        await pilot.press("c")
        screen = await screen_of(pilot, CaptureScreen)
        banner, panel = screen.query_one(Banner), screen.query_one(FaultPanel)
        await until(pilot, lambda: banner.action.startswith("Step 1 of 1 - seat A"), "capturing")
        puppet.silent = 4
        await until(pilot, lambda: banner.action.startswith("PAUSED - joint 4"), "paused")
        await pilot.pause(6.0)
        puppet.silent = None
        await until(pilot, lambda: not banner.action.startswith("PAUSED"), "going on")
        await until(pilot, lambda: any("recovered" in line for line in panel.lines), "recovered")
        assert panel.counts == {"silent": 1}, panel.lines
        assert str(panel.render()).startswith("faults: 1 incident")
        journal = screen.runner.journal
        assert journal.fault_counts == {"silent": 1}
        assert len({f.incident for f in journal.faults}) == 1
        assert screen.runner.reopened >= 1  # the silence did outlast a reopen


async def test_encoders_that_cannot_be_opened_pause_with_what_to_check(tmp_path, profile):
    opens = []

    def no_encoders():
        opens.append(1)
        raise DriverInitError("no encoders in this test")

    session = make_session(tmp_path, profile, None, opener=no_encoders)
    async with ArmcalApp(session).run_test(size=SIZES[0]) as pilot:
        live = await screen_of(pilot, LiveScreen)
        faults = live.query_one(FaultPanel)
        await until(pilot, lambda: len(opens) >= 2 and live.fault_log, "retried")
        assert faults.counts == {"open": 1}  # failed opens in a row: one incident
        assert len(live.fault_log) == 1  # and told once
        assert live.query_one(Banner).action == (
            "FAULT - the encoders are not answering; the angles are stale"
        )
        await pilot.press("c")
        capture = await screen_of(pilot, CaptureScreen)
        banner = capture.query_one(Banner)
        await until(pilot, lambda: banner.action.startswith("PAUSED - no answer"), "paused")
        assert capture.query_one(FaultPanel).lines == ("encoders not opening, ongoing",)
        assert "no encoders in this test" in capture.fault_log[-1]


async def run_identification(pilot) -> CalibrateScreen:
    """Go to the calibrate screen and press r there."""
    await pilot.press("i")
    screen = await screen_of(pilot, CalibrateScreen)
    await until(pilot, lambda: "r" in footer_keys(pilot.app), "r offered")
    await pilot.press("r")
    return screen


@pytest.mark.usefixtures("light_report")  # the card, not the report, is the subject
@pytest.mark.parametrize("size", SIZES)
async def test_result_card_verdict_and_the_overwrite_question(tmp_path, profile, size):
    settings = captured_journal(tmp_path / "session.json", profile, 40, seats=("A", "B"))
    # a passing result: 80 poses' 95 % bound (33 um) is over the default 25 um
    session = make_session(tmp_path, profile, None, capture=settings, tolerances=PASSING)
    async with ArmcalApp(session).run_test(size=size) as pilot:
        screen = await run_identification(pilot)
        banner = screen.query_one(Banner)
        await until(pilot, lambda: banner.kind in ("done", "fail"), "identification ends")
        assert banner.action.startswith("PASS - held-out largest deviation ")
        assert banner.action.endswith(" <= 60 um")
        assert "predicted worst point (95 % bound) " in banner.action
        await until(pilot, lambda: banner.detail == "wrote params.toml", "written")
        card = str(screen.query_one("#card").render()).splitlines()
        (folder,) = (tmp_path / "params.reports").glob("*-calibration")  # the record's own
        assert card[:6] == [
            f"parameter file {session.out_path}",
            f"report folder {folder}",
            "  report.pdf (also report.html, report.json)",
            "recorded as calibration 1",
            "next: press v to verify here (seats V1,V2, 10 poses each; no bar)",
            f"  or run: armcal verify --seats V1,V2 --params {session.out_path}",
        ]
        top = card.index("PASS against the tolerances:")
        assert card[top + 4 + len(screen.result.verdict.figures)].split()[0] == "F"
        assert "outlier screening: 0 of 80 poses excluded" in card
        assert not any(line.startswith("bar ") for line in card)  # no bar, no bar rows
        card = "\n".join(card)
        assert " um" in card and " mdeg" in card  # parameter changes carry their units
        assert pilot.app.status == 0
        stages = str(screen.query_one(IdentifyStages).render())
        assert stages == "[x] identifiability, least squares, validation, refit on all poses"
        first = session.out_path.read_bytes()
        await pilot.press("r")  # again: the file exists now, so it asks
        said = await question_text(pilot)
        assert f"{session.out_path} exists" in said and "new result PASSES" in said
        await pilot.press("n")
        await until(pilot, lambda: "attempt recorded" in banner.detail, "kept")
        assert session.out_path.read_bytes() == first
        assert "recorded as calibration 2, parameter file not written" in str(
            screen.query_one("#card").render()
        )
        await pilot.press("r")
        await screen_of(pilot, OverwriteQuestion)
        await pilot.press("y")
        await until(pilot, lambda: "previous kept as params.toml.bak" in banner.detail, "y")
    assert (tmp_path / "params.toml.bak").read_bytes() == first
    assert read_parameter_file(session.out_path).identification["pose_count"] == 80
    # r again identified the same poses: recorded as a re-identification, the same data hash;
    # the attempt whose file was kept is recorded too, and says so
    first_record, kept, again = api.history()
    assert (first_record.session, kept.session, again.session) == ("new",) + ("reidentified",) * 2
    assert first_record.data_sha256 == again.data_sha256 == kept.data_sha256
    assert kept.figures["parameter_file_written"] is False and kept.files["parameter_file"] is None
    assert again.figures["parameter_file_written"] is True


@pytest.mark.usefixtures("light_report")  # the card, not the report, is the subject
async def test_a_failed_result_keeps_a_passing_file_by_default_and_exits_1(tmp_path, profile):
    settings = captured_journal(tmp_path / "session.json", profile, 40, seats=("A", "B"))
    # the first file passes: 80 poses' 95 % bound (33 um) is over the default 25 um
    session = make_session(tmp_path, profile, None, capture=settings, tolerances=PASSING)
    app = ArmcalApp(session)
    async with app.run_test(size=SIZES[0]) as pilot:
        banner = (await run_identification(pilot)).query_one(Banner)
        await until(pilot, lambda: banner.detail == "wrote params.toml", "the passing file")
    passing = session.out_path.read_bytes()
    tight = dataclasses.replace(session, tolerances=Tolerances(1e-6, 1e-6))
    app = ArmcalApp(tight)
    async with app.run_test(size=SIZES[0]) as pilot:
        screen = await run_identification(pilot)
        said = await question_text(pilot)
        assert "is not known to have failed" in said
        assert "The new result FAILED its tolerances (held-out largest deviation" in said
        assert "do not load it into the controller" in said
        await pilot.press("enter")  # Enter keeps the passing file; only y writes over it
        banner = screen.query_one(Banner)
        await until(pilot, lambda: "attempt recorded" in banner.detail, "kept")
        card = str(screen.query_one("#card").render()).splitlines()
        top = next(k for k, line in enumerate(card) if line.startswith("FAIL - "))
        first = next(k for k in range(top, len(card)) if card[k].startswith("  FAILED "))
        head = " ".join(line.strip() for line in card[top:first])  # wrapped whole at 80
        assert head.endswith("over tolerance: do not load it into the controller")
        assert "next: capture more poses, more seats or a bar (c), and calibrate again" in card
        await pilot.press("q")
    assert app.return_code == 1
    assert session.out_path.read_bytes() == passing
    _, failed = api.history()
    assert failed.passed is False and failed.figures["parameter_file_written"] is False
    assert failed.figures["figures_um"]["largest_deviation_um"] > 0.001


@pytest.mark.parametrize(("how", "status"), [("ctrl+c", 130), ("q", 130), ("hup", 129)])
async def test_ctrl_c_q_after_its_question_and_a_hang_up_save_the_journal(
    tmp_path, profile, seats, how, status
):
    settings = CaptureSettings(seats=("A", "B"), poses_per_seat=3, hold_s=0.1)
    async with puppet_capture(tmp_path, profile, settings, seats, SIZES[0]) as (
        pilot,
        screen,
        puppet,
    ):
        bars = screen.query_one(SeatBars)
        await until(pilot, lambda: "enter" in footer_keys(pilot.app), "seat A prompt")
        await pilot.press("enter")
        puppet.angles = seats["A"][1]
        await until(pilot, lambda: bars.counts.get("A") == 1, "a pose captured")
        if how == "q":
            await pilot.press("q")
            said = await question_text(pilot, QuitQuestion)
            assert "session.json keeps its 1 pose: run the same armcal tui command again" in said
            await pilot.press("q")
        elif how == "ctrl+c":  # a key in the terminal's raw mode: no Textual pop-up
            await pilot.press("ctrl+c")
        else:
            os.kill(os.getpid(), signal.SIGHUP)
        await until(pilot, lambda: pilot.app.return_code is not None, "the app ends")
    assert pilot.app.return_code == status
    assert len(read_journal(tmp_path / "session.json").poses) >= 1  # it went on under the question


@pytest.mark.usefixtures("light_report")  # the card, not the report, is the subject
async def test_reidentify_identifies_the_finished_session_and_captures_nothing(tmp_path, profile):
    settings = captured_journal(tmp_path / "session.json", profile, 40, seats=("A", "B"))
    before = (tmp_path / "session.json").read_bytes()
    # a passing result, written: 80 poses' 95 % bound (33 um) is over the default 25 um
    session = make_session(
        tmp_path, profile, None, capture=settings, reidentify=True, tolerances=PASSING
    )
    async with ArmcalApp(session).run_test(size=SIZES[0]) as pilot:
        live = await screen_of(pilot, LiveScreen)
        said = live.query_one(Banner).action
        assert said == "RE-IDENTIFY - press i to identify the 80 captured poses"
        assert live.reader is None  # no encoders read: nothing to capture
        await pilot.press("c")
        capture = await screen_of(pilot, CaptureScreen)
        banner = capture.query_one(Banner)
        await until(pilot, lambda: banner.action.startswith("NOTHING TO CAPTURE"), "said")
        assert banner.action.endswith("press i to identify the 80 captured poses")
        assert capture.runner is None
        banner = (await run_identification(pilot)).query_one(Banner)
        await until(pilot, lambda: banner.detail == "wrote params.toml", "written")
    (record,) = api.history()
    assert record.session == "reidentified"
    assert record.data_sha256 == read_journal(tmp_path / "session.json").pose_data().digest()
    assert (tmp_path / "session.json").read_bytes() == before  # nothing captured


@pytest.mark.usefixtures("light_report")  # the card, not the report, is the subject
async def test_a_result_outside_the_tolerance_fails(tmp_path, profile):
    settings = captured_journal(tmp_path / "session.json", profile, 40)
    tight = Tolerances(1e-6, 1e-6)
    session = make_session(tmp_path, profile, None, capture=settings, tolerances=tight)
    async with ArmcalApp(session).run_test(size=SIZES[0]) as pilot:
        banner = (await run_identification(pilot)).query_one(Banner)
        await until(pilot, lambda: banner.kind in ("done", "fail"), "identification ends")
        assert banner.kind == "fail" and banner.action.startswith("FAIL - held-out largest ")
        assert banner.action.endswith(" > 0.001 um")


async def test_identification_can_be_cancelled_and_writes_nothing(tmp_path, profile):
    settings = captured_journal(tmp_path / "session.json", profile, 40)
    slow = IdentifySettings(algorithm="mcso", swarm=SwarmSettings(iterations=1_000_000))
    session = make_session(tmp_path, profile, None, capture=settings, identify=slow)
    async with ArmcalApp(session).run_test(size=SIZES[0]) as pilot:
        screen = await run_identification(pilot)
        stages = screen.query_one(IdentifyStages)
        await until(pilot, lambda: stages.iteration > 0, "swarm iterations reported")
        swarm = str(stages.render()).splitlines()[1]
        assert re.fullmatch(
            r"\[>\] swarm \(mcso\)  \d+/1000000 \d+ %  about \d+ (s|min) left", swarm
        )
        assert footer_keys(pilot.app) == {"x", "l", "c", "q"}
        await pilot.press("x")
        banner = screen.query_one(Banner)
        await until(pilot, lambda: banner.action.startswith("CANCELLED"), "cancelled")
    assert not session.out_path.exists()


async def test_an_incomplete_capture_is_not_identified(tmp_path, profile):
    captured_journal(tmp_path / "session.json", profile, 5)
    more = CaptureSettings(seats=("A",), poses_per_seat=10)
    session = make_session(tmp_path, profile, None, capture=more)
    async with ArmcalApp(session).run_test(size=SIZES[0]) as pilot:
        await pilot.press("i")
        banner = (await screen_of(pilot, CalibrateScreen)).query_one(Banner)
        await until(pilot, lambda: banner.action.startswith("CAPTURE INCOMPLETE"), "refusal")
        assert banner.detail == "capture incomplete (A 5/10 poses)"
        assert "r" not in footer_keys(pilot.app)
    assert not session.out_path.exists()


async def test_driver_messages_show_as_they_are_not_as_markup():
    class Panel(App[None]):
        def compose(self):
            yield RecentEvents("events")

    async with Panel().run_test() as pilot:
        recent = pilot.app.query_one(RecentEvents)
        recent.add(["joint 2 (node 2): bad frame [crc]", "fault: answer after SYNC 7 [/late]"])
        await pilot.pause()
        assert str(recent.render()).splitlines() == [
            "joint 2 (node 2): bad frame [crc]",
            "fault: answer after SYNC 7 [/late]",
        ]


@pytest.mark.parametrize("size", SIZES)
async def test_faults_are_told_by_incident_and_joint(tmp_path, profile, seats, size):
    """A 6 s silence is one incident on its joint, red and stale while it lasts; a late SYNC
    (host timing) blames no encoder."""
    settings = CaptureSettings(seats=("A",), poses_per_seat=5, auto_seat=True)
    session = make_session(tmp_path, profile, None, capture=settings)
    machine = CaptureMachine(settings, profile.nominal)
    for s in visits(seats["A"][:2], t0_s=T_S):
        machine.feed(s)
    before = machine.progress()  # the last sample before the silence
    async with FrozenApp(session).run_test(size=size) as pilot:
        await pilot.press("c")
        screen = await screen_of(pilot, CaptureScreen)
        banner, angles = screen.query_one(Banner), screen.query_one(JointAngles)
        panel = screen.query_one(FaultPanel)
        silent = fault("silent", 4, "joint 4 (node 4) did not answer", before.sample_s + 0.1)
        for _ in range(5):  # the runner's updates while it lasts: the same incident each time
            screen.show_update(CaptureView(before, (), [silent], {"silent": 1}))
        await pilot.pause()
        assert banner.action == "PAUSED - joint 4 not answering; hold still"
        assert panel.counts == {"silent": 1} and panel.lines == ("J4 silent, ongoing",)
        assert angles.status == ("OK", "OK", "OK", "FAULT", "OK", "OK") and angles.stale
        assert len(screen.fault_log) == 1
        back = dataclasses.replace(before, sample_s=silent.start_s + 6.2)
        screen.show_update(
            CaptureView(back, (), [silent.ended(silent.start_s + 6.1)], {"silent": 1})
        )
        await pilot.pause()
        assert banner.action.startswith("Step 1 of 1 - seat A")
        assert panel.lines == ("J4 silent 6.1 s, recovered",)
        assert angles.status == ("OK",) * 6 and not angles.stale
        late = fault("host-timing", None, "SYNC 130 answered late", back.sample_s + 1, incident=2)
        later = dataclasses.replace(back, sample_s=late.start_s + 0.02)
        screen.show_update(
            CaptureView(later, (), [late.ended(later.sample_s)], {"silent": 1, "host-timing": 1})
        )
        await pilot.pause()
        assert panel.lines == ("J4 silent 6.1 s, recovered", "host timing: 1 pose dropped")
        assert angles.status == ("OK",) * 6 and "not answering" not in banner.action
        assert str(panel.render()).startswith("faults: 2 incidents (host-timing 1, silent 1)\n")


async def test_the_guide_names_a_joint_that_has_not_swung_enough(tmp_path, profile, seats):
    settings = CaptureSettings(seats=("A",), poses_per_seat=8, hold_s=0.1, auto_seat=True)
    async with puppet_capture(tmp_path, profile, settings, seats, SIZES[0]) as (pilot, screen, p):
        bars = screen.query_one(SeatBars)
        for k, pose in enumerate(seats["A"][:6]):
            p.angles = pose
            await until(pilot, lambda k=k: bars.counts.get("A") == k + 1, "pose captured")
        recent = screen.query_one(RecentEvents)
        prompt = r"joint \d has covered \d+ deg in seat A; swing it through at least \d+ deg"
        await until(pilot, lambda: any(re.fullmatch(prompt, e) for e in recent.lines), "prompt")


async def test_a_guided_capture_shows_the_forecast_against_the_target(tmp_path, profile, seats):
    from test_tui_snapshots import capturing, guided_view

    settings = CaptureSettings(seats=("A", "B"), poses_per_seat=20, max_poses=160)
    session = make_session(tmp_path, profile, None, capture=settings, target_um=8.0)
    async with FrozenApp(session).run_test(size=SIZES[0]) as pilot:
        await pilot.press("c")
        screen = await screen_of(pilot, CaptureScreen)
        machine, events = capturing(session, seats, 5)
        forecast = screen.query_one(GuidedForecast)
        assert str(forecast.render()).startswith("target 8 um (2 sigma): forecast after")
        needed = PosesNeeded(96, 150)
        screen.show_update(guided_view(machine, events, reached=False, needed=needed))
        text = str(forecast.render())
        assert text == (
            "predicted worst point 5.1, length 9.8 um (2 sigma, 96 poses); target 8 um\n"
            "forecast waits for 12 poses in A (5 so far)\n"  # why the figures have not moved
            "poses needed: 96 to about 150 of at most 160"
        )
        to_come = dataclasses.replace(
            guided_view(machine, events, reached=False, needed=PosesNeeded(80, 2940, ("B",))),
            forecast=Update(40, {"A": 40}, Forecast(SimpleNamespace(worst_point_um=56.0,
                            worst_length_um=None), {}), 0.04),
        )  # fmt: skip
        screen.show_update(to_come)  # seat B yet to come: a range, never "out of reach"
        assert str(forecast.render()).splitlines()[2] == (
            "poses needed: 80 to about 2940 of at most 160 (B not in the forecast yet)"
        )
        screen.show_update(guided_view(machine, [], reached=True))  # back within reach
        assert (
            str(forecast.render()).splitlines()[0].endswith("(2 sigma, 96 poses); < 8 um REACHED")
        )
        screen.on_capture_screen_ended(CaptureScreen.Ended(RunResult(True, False, 96, 0, 0, 0)))
        banner = screen.query_one(Banner)
        assert banner.action == "TARGET 8 um REACHED - the capture is done; press i to calibrate"


async def test_the_banner_follows_the_probe_and_a_warning_stays_until_one_of_its_weight(
    tmp_path, profile, seats
):
    """Seat A full, the machine moves on to B on its own: while the probe still sits in A the
    banner says to move it there, never "seat B: ..."; "pose undone" outlasts the prompts."""
    settings = CaptureSettings(seats=("A", "B"), poses_per_seat=2, hold_s=0.1, auto_seat=True)
    size = SIZES[0]
    async with puppet_capture(tmp_path, profile, settings, seats, size) as (pilot, screen, puppet):
        banner, bars = screen.query_one(Banner), screen.query_one(SeatBars)
        await until(pilot, lambda: bars.counts.get("A") == 1, "first pose")
        await pilot.press("u")
        await until(pilot, lambda: bars.counts.get("A") == 0, "undone")
        undone = banner.detail
        assert undone.startswith("pose ") and "undone" in undone
        prompt = CaptureEvent(EventKind.PROMPT, "swing joint 4", T_S, "A")  # the guide's advice
        screen.show_update(dataclasses.replace(screen_view(screen), events=(prompt,)))
        assert banner.detail == undone  # lighter: it does not replace the warning
        puppet.angles = seats["A"][1]
        await until(pilot, lambda: bars.counts.get("A") == 1, "captured: moved on")
        screen.show_update(dataclasses.replace(screen_view(screen), events=(prompt,)))
        assert banner.detail == "swing joint 4"  # the warning is over: advice shows again
        puppet.angles = seats["A"][2]
        await until(pilot, lambda: bars.counts.get("A") == 2, "seat A full")
        puppet.angles = seats["A"][3]  # the probe stays in A: a still pose there
        moving = "Step 2 of 2 - move the probe from seat A to seat B"
        await until(pilot, lambda: banner.action == moving, "told to move the probe")
        assert bars.counts == {"A": 2, "B": 0}
        puppet.angles = seats["B"][0]
        await until(pilot, lambda: bars.counts.get("B") == 1, "a pose in B")
        assert banner.action.startswith("Step 2 of 2 - seat B: ")


def screen_view(screen: CaptureScreen) -> CaptureView:
    """The capture screen's latest snapshot as a view with no events."""
    return CaptureView(screen.progress, (), (), {})


@pytest.mark.usefixtures("light_report")  # the card and the verdict are the subject
async def test_the_card_verifies_on_the_same_screen_as_armcal_verify_judges(tmp_path, profile):
    settings = captured_journal(tmp_path / "session.json", profile, 40, seats=("A", "B"))
    truth = simulate_capture(profile, seats=["V1", "V2"], n_per_seat=5, seed=4, noise=NO_NOISE)
    poses = {s: truth.data.readings_deg[truth.data.seats == s] for s in ("V1", "V2")}
    plan = VerifyPlan(CaptureSettings(seats=("V1", "V2"), poses_per_seat=5, hold_s=0.1))
    puppet = PuppetSource()
    puppet.angles = poses["V1"][0]
    # a passing result, which the card offers to verify: 80 poses' 95 % bound (33 um) is over
    # the default 25 um
    session = make_session(
        tmp_path, profile, None, capture=settings, opener=puppet, tolerances=PASSING
    )
    session = dataclasses.replace(session, verification=plan)
    app = ArmcalApp(session)
    async with app.run_test(size=SIZES[0]) as pilot:
        screen = await run_identification(pilot)
        await until(pilot, lambda: "v" in footer_keys(pilot.app), "v offered")
        card = str(screen.query_one("#card").render())
        assert "next: press v to verify here (seats V1,V2, 5 poses each; no bar)" in card
        await pilot.press("v")
        verify = await screen_of(pilot, VerifyScreen)
        banner, bars = verify.query_one(Banner), verify.query_one(SeatBars)
        for seat in ("V1", "V2"):
            await until(pilot, lambda: "enter" in footer_keys(pilot.app), f"{seat} prompt")
            assert banner.action.endswith(f"put the probe in seat {seat}, then press Enter")
            await pilot.press("enter")
            for k, pose in enumerate(poses[seat]):
                puppet.angles = pose
                await until(pilot, lambda k=k, s=seat: bars.counts.get(s, 0) > k, "captured")
        await until(pilot, lambda: banner.action.startswith("VERIFICATION "), "judged")
        said = banner.action
        await pilot.press("q")
    calibration, verification = api.history()
    assert verification.kind == "verification"
    assert verification.verified_record == calibration.id  # linked to its calibration
    # armcal verify's verdict on the same poses
    captured = read_journal(tmp_path / "params.verify.json").pose_data()
    again = api.verify(session.out_path, profile, poses=captured, tolerances=session.tolerances)
    assert said.startswith("VERIFICATION PASSED" if again.passed else "VERIFICATION FAILED")
    assert app.return_code == (0 if again.passed else 1)


async def test_the_verification_redraws_its_footer_only_when_its_keys_change(tmp_path, profile):
    """A footer redraw rebuilds it: one at each progress update (10 a second) left a loaded
    machine's verification screen 30 s behind the capture, frozen to the technician."""
    plan = VerifyPlan(CaptureSettings(seats=("V1", "V2"), poses_per_seat=5, hold_s=0.1))
    session = dataclasses.replace(make_session(tmp_path, profile, None), verification=plan)
    async with FrozenApp(session).run_test(size=SIZES[0]) as pilot:
        pilot.app.switch_screen("verify")
        screen = await screen_of(pilot, VerifyScreen)
        await pilot.pause()
        offers = []  # Enter's offer at each redraw
        screen.refresh_bindings = lambda: offers.append(screen.check_action("confirm_seat", ()))
        waits = [(CaptureState.WAIT_SEAT, 0)] * 10
        for state, n in [*waits, *[(CaptureState.MOVING, k) for k in range(10)]]:
            progress = Progress(state, "V1", {"V1": n}, 5, 0, 0, None, None, None)
            screen.on_verify_screen_update(VerifyScreen.Update(progress, ()))
        assert offers == [True, False]
