"""SVG snapshots of every screen at 80x24 and 120x40 (live, capture running, guided and paused,
identification, result PASS and FAIL, re-identify, resumed, verification), compared with the
committed ones in ``tests/__snapshots__``: the screens are shown fixed data (no encoder
workers, no identification or verification worker, no clock), so the pictures are the same on
every run.
Update them after a deliberate change with ``pytest tests/test_tui_snapshots.py
--snapshot-update`` and look at the SVGs before committing."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from capture_helpers import OK6, sample, seats_fixture, visits  # noqa: F401 - fixture
from tui_helpers import (
    PASSING,
    FrozenApp,
    captured_journal,
    fault,
    make_session,
    screen_text,
    unreadable,
)

from armcal import api
from armcal.acquisition.capture import CaptureMachine, CaptureSettings
from armcal.acquisition.guidance import Update, joint_coverage_deg
from armcal.acquisition.journal import SessionPlan, read_journal
from armcal.api import Stage, Tolerances
from armcal.calib.forecast import Forecast, PosesNeeded
from armcal.calib.identify import identify
from armcal.tui.overwrite import OverwriteQuestion
from armcal.tui.screens import CaptureView
from armcal.tui.session import LiveReading, Session, VerifyPlan
from armcal.tui.verify import VerifyScreen

POSE_DEG = (10.0, -20.0, 30.0, -40.0, 50.0, -60.0)
SILENT = "joint 4 (node 4) did not answer SYNC 812 within 20 ms"
LATE = "every encoder's answer to SYNC 130 came after SYNC 131: the host was late; 2 poses dropped"
#: The wall-clock instant of the fixed data (s since the epoch).
T_S = 1_797_000_000.0
#: Every screen at the smallest supported terminal and a common larger one.
SIZES = pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])


def readable_snapshot(snap_compare, app, show, size) -> bool:
    """The screen ``show`` leaves matches its snapshot, and its text reads whole at its size
    (:func:`tui_helpers.unreadable`: no cut figure, wrapped bar, split length, wrong plural)."""

    async def shown(pilot):
        await show(pilot)
        await pilot.pause()
        lines = screen_text(pilot.app)
        if os.environ.get("ARMCAL_SHOW_SCREENS"):
            print("\n".join(lines))
        assert not unreadable(lines), "\n".join(["", *lines, "", *unreadable(lines)])

    return snap_compare(app, run_before=shown, terminal_size=size)


@pytest.fixture(name="session")
def session_fixture(tmp_path, monkeypatch, profile) -> Session:
    """Two seats of 20 poses, files named relative to the test's folder (as shown)."""
    monkeypatch.chdir(tmp_path)
    settings = CaptureSettings(seats=("A", "B"), poses_per_seat=20)
    return make_session(
        Path(),
        profile,
        None,
        capture=settings,
        source_name="can vcan0",
        journal_path=Path("session.json"),
        out_path=Path("params.toml"),
    )


@SIZES
def test_live_screen_with_a_silent_joint(snap_compare, session, size):
    async def show(pilot):
        screen = pilot.app.screen
        reading = sample(T_S, POSE_DEG)
        screen.show_reading(LiveReading(reading, None, {}))
        silent = fault("silent", 4, SILENT, T_S)
        screen.show_reading(LiveReading(None, silent, {"silent": 1}))

    assert readable_snapshot(snap_compare, FrozenApp(session), show, size)


def capturing(session: Session, seats, poses: int):
    """A machine that has captured ``poses`` poses in seat A, and what it said."""
    machine = CaptureMachine(session.capture, session.profile.nominal, poses=())
    events = machine.confirm_seat(T_S)
    for s in visits(seats["A"][:poses], t0_s=T_S):
        events += machine.feed(s)
    return machine, events


async def capture_shown(pilot, session: Session, seats, poses: int):
    """The capture screen opened (c), and a machine that captured ``poses`` poses in A."""
    await pilot.press("c")
    await pilot.pause()
    return capturing(session, seats, poses)


@SIZES
def test_capture_screen(snap_compare, session, seats, size):
    async def show(pilot):
        machine, events = await capture_shown(pilot, session, seats, 5)
        late = fault("host-timing", None, LATE, T_S + 1, end_s=T_S + 1.02)
        screen = pilot.app.screen
        covered = tuple(joint_coverage_deg(np.array([p.readings_deg for p in machine.poses])))
        screen.show_update(
            CaptureView(machine.progress(), events, [late], {"host-timing": 1}, covered)
        )

    assert readable_snapshot(snap_compare, FrozenApp(session), show, size)


def guided_view(machine, events, *, reached: bool, needed=None) -> CaptureView:
    """A guided capture's view: a forecast of 5.1 um point and 9.8 um length error."""
    prediction = SimpleNamespace(worst_point_um=5.1, worst_length_um=9.8)
    update = Update(96, {"A": 48, "B": 48}, Forecast(prediction, {"A": 5.0}), 0.04)
    view = CaptureView(machine.progress(), events, [], {}, None, update, reached, needed)
    return dataclasses.replace(view, basis="live fit")


@SIZES
def test_guided_capture_screen(snap_compare, session, seats, size):
    needed = PosesNeeded(96, 576)
    guided = dataclasses.replace(session, target_um=4.0)

    async def show(pilot):
        machine, events = await capture_shown(pilot, guided, seats, 5)
        pilot.app.screen.show_update(guided_view(machine, events, reached=False, needed=needed))

    assert readable_snapshot(snap_compare, FrozenApp(guided), show, size)


@SIZES
def test_capture_screen_paused_by_a_silent_joint(snap_compare, session, seats, size):
    async def show(pilot):
        machine, events = await capture_shown(pilot, session, seats, 3)
        silent = fault("silent", 4, SILENT, T_S + 60)
        pilot.app.screen.show_update(
            CaptureView(machine.progress(), events, [silent], {"silent": 1})
        )

    assert readable_snapshot(snap_compare, FrozenApp(session), show, size)


@SIZES
def test_identification_screen(snap_compare, session, size):
    captured_journal(Path("session.json"), session.profile, 20, seats=("A", "B"))

    async def show(pilot):
        await pilot.press("i")
        await pilot.pause()
        screen = pilot.app.screen
        screen.show_start()
        screen.show_step(Stage.SWARM, 2427, 0.05382, 3.0)

    identifying = dataclasses.replace(
        session, identify=dataclasses.replace(session.identify, algorithm="mcso+lm")
    )
    assert readable_snapshot(snap_compare, FrozenApp(identifying), show, size)


def fixed_result(session: Session):
    """An identification of a fixed journal (no clock in it) and its poses."""
    captured_journal(Path("session.json"), session.profile, 20, seats=("A", "B"))
    data = read_journal(Path("session.json")).pose_data()
    result = identify(data, session.profile, settings=session.identify)
    return dataclasses.replace(result, time_s=1.0), data


def failing(session: Session):
    """The session with 1 um tolerances, and its fixed result (a FAIL) and poses."""
    tight = dataclasses.replace(session, tolerances=Tolerances(0.001, 0.001))
    return tight, *fixed_result(tight)


async def result_shown(pilot, session: Session, result, data):
    """The calibrate screen (i) showing ``result``: the screen and the verdict."""
    await pilot.press("i")
    await pilot.pause()
    screen = pilot.app.screen
    screen.show_start()
    screen.show_result(result, data)
    return screen, api.judge(result, session.tolerances)


REPORT = Path("params.reports/20261217T080000Z-calibration/report.html")


@SIZES
def test_result_screen(snap_compare, session, size):
    # a PASS card: 40 poses' 95 % bound (50 um) is over the default 25 um
    session = dataclasses.replace(session, tolerances=PASSING)
    result, data = fixed_result(session)

    async def show(pilot):
        screen, judged = await result_shown(pilot, session, result, data)
        backup = Path("params.toml.bak")
        done = api.Finished("PASS", session.out_path, [REPORT], 1, None, backup, verdict=judged)
        screen.finished = done
        screen.show_written(done)

    assert readable_snapshot(snap_compare, FrozenApp(session), show, size)


@SIZES
def test_failed_result_screen_kept_the_passing_file(snap_compare, session, size):
    tight, result, data = failing(session)

    async def show(pilot):
        screen, judged = await result_shown(pilot, tight, result, data)
        done = api.Finished("FAIL", None, [REPORT], 2, verdict=judged, kept=tight.out_path)
        screen.show_written(done)

    assert readable_snapshot(snap_compare, FrozenApp(tight), show, size)


@SIZES
def test_reidentify_opens_on_its_instruction(snap_compare, session, size):
    captured_journal(Path("session.json"), session.profile, 20, seats=("A", "B"))
    again = dataclasses.replace(session, plan=SessionPlan(session.plan.path, "reidentify"))

    async def show(pilot):
        await pilot.pause()

    assert readable_snapshot(snap_compare, FrozenApp(again), show, size)


@SIZES
def test_resumed_capture_says_what_it_resumed(snap_compare, session, seats, size):
    captured_journal(Path("session.json"), session.profile, 12, seats=("A", "B"))
    journal = read_journal(Path("session.json"))
    journal.started_utc = "2026-12-17T08:00:00Z"  # no clock in the picture
    journal.save()

    async def show(pilot):
        machine, events = await capture_shown(pilot, session, seats, 3)
        pilot.app.screen.show_update(CaptureView(machine.progress(), events, [], {}))

    assert readable_snapshot(snap_compare, FrozenApp(session), show, size)


@SIZES
def test_verification_screen(snap_compare, session, seats, size):
    plan = VerifyPlan(CaptureSettings(seats=("V1", "V2"), poses_per_seat=10))
    verifying = dataclasses.replace(session, verification=plan)
    lines = [
        "verification of params.toml",
        "  seat V1 (10 poses): largest deviation 9.4 um, 2 sigma 7.1 um (tolerance 25.0 um) pass",
        "  seat V2 (10 poses): largest deviation 11.2 um, 2 sigma 8.0 um (tolerance 25.0 um) pass",
        "verification PASSED: largest deviation 11.2 um",
        "report params.reports/20261217T081500Z-verification/report.html",
        "recorded as verification 2",
    ]

    async def show(pilot):
        pilot.app.switch_screen("verify")
        await pilot.pause()
        screen = pilot.app.screen
        machine = CaptureMachine(plan.capture, session.profile.nominal, poses=())
        events = machine.confirm_seat(T_S)
        screen.on_verify_screen_update(VerifyScreen.Update(machine.progress(), events))
        screen.on_verify_screen_ended(VerifyScreen.Ended(lines, 0, lines[3]))

    assert readable_snapshot(snap_compare, FrozenApp(verifying), show, size)


@SIZES
def test_live_screen(snap_compare, session, size):
    """Before the capture: the angles with the arc each joint swept, and the tip and "faults:
    none" on one line (no empty fault panel)."""

    async def show(pilot):
        screen = pilot.app.screen
        for k in range(10):  # every joint turned by 4.5 deg a step: 40.5 deg swept
            angles = tuple(a + 4.5 * k for a in POSE_DEG)
            screen.show_reading(LiveReading(sample(T_S + k, angles), None, {}))

    assert readable_snapshot(snap_compare, FrozenApp(session), show, size)


@SIZES
def test_fault_log(snap_compare, session, size):
    async def show(pilot):
        screen = pilot.app.screen
        screen.show_reading(LiveReading(sample(T_S, POSE_DEG), None, {}))
        for k in range(3):
            silent = fault("silent", 4, f"{SILENT} ({k + 1})", T_S + k, incident=k + 1)
            screen.show_reading(LiveReading(None, silent, {"silent": k + 1}))
        await pilot.press("f")

    assert readable_snapshot(snap_compare, FrozenApp(session), show, size)


@SIZES
def test_quit_question_mid_capture(snap_compare, session, seats, size):
    async def show(pilot):
        machine, events = await capture_shown(pilot, session, seats, 5)
        pilot.app.screen.show_update(CaptureView(machine.progress(), events, [], {}))
        await pilot.press("q")

    assert readable_snapshot(snap_compare, FrozenApp(session), show, size)


@SIZES
def test_guided_capture_with_a_seat_to_come(snap_compare, session, seats, size):
    """A 4-seat plan with 2 bars at 60 poses in A, B, C: the forecast waits for 12 poses in D,
    the poses needed are a range that names D, never "out of reach"."""
    capture = CaptureSettings(seats=("A", "B", "C", "D"), poses_per_seat=20, max_poses=320)
    bars = (api.LengthReference("A", "B", 300.0), api.LengthReference("C", "B", 300.0))
    guided = dataclasses.replace(session, capture=capture, lengths=bars, target_um=8.0)

    async def show(pilot):
        machine, _ = await capture_shown(pilot, guided, seats, 5)
        progress = dataclasses.replace(
            machine.progress(), seat="D", counts={"A": 20, "B": 20, "C": 20, "D": 5}
        )
        prediction = SimpleNamespace(worst_point_um=55.2, worst_length_um=56.0)
        update = Update(60, {"A": 20, "B": 20, "C": 20}, Forecast(prediction, {}), 0.06)
        needed = PosesNeeded(80, 2940, ("D",))
        view = CaptureView(progress, (), [], {}, None, update, False, needed, "live fit")
        pilot.app.screen.show_update(view)

    assert readable_snapshot(snap_compare, FrozenApp(guided), show, size)


@SIZES
def test_overwrite_question_for_a_failed_result(snap_compare, session, size):
    tight, result, data = failing(session)

    async def show(pilot):
        _, judged = await result_shown(pilot, tight, result, data)
        pilot.app.push_screen(OverwriteQuestion("params.toml", judged, old_passes=True))

    assert readable_snapshot(snap_compare, FrozenApp(tight), show, size)
