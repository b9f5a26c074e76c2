"""Guided capture: coverage prompts on synthetic captures, the target stop rule, seat advice,
the forecast worker that never blocks the reading loop, and a guided simulated acquisition."""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass

import numpy as np
import pytest
from encoder_helpers import no_leaks  # noqa: F401 - autouse

from armcal import cli
from armcal.acquisition.capture import CaptureMachine, CaptureSettings, CaptureState
from armcal.acquisition.capture_events import CapturedPose, CaptureEvent, EventKind, Stillness
from armcal.acquisition.guidance import GuidanceSettings, Guide, joint_coverage_deg, needed_text
from armcal.acquisition.journal import read_journal
from armcal.calib.forecast import (
    Forecast,
    LiveForecast,
    PosesNeeded,
    forecast_poses,
    poses_needed,
)
from armcal.calib.posedata import PoseData
from armcal.calib.residuals import LengthReference
from armcal.sim_fixtures.arm import simulate_capture

STILL = Stillness(0.25, 50, (0.0,) * 6, None)


@dataclass(frozen=True)
class Predicted:
    """A stand-in prediction: the two figures the guide reads."""

    worst_point_um: float
    worst_length_um: float | None = None


def machine_with(data: PoseData, seats=None, poses_per_seat=10, max_poses=None) -> CaptureMachine:
    seats = tuple(seats or data.seat_names)
    settings = CaptureSettings(
        seats=seats, poses_per_seat=poses_per_seat, max_poses=max_poses, auto_seat=True
    )
    poses = [
        CapturedPose(str(seat), float(i), tuple(r.tolist()), STILL)
        for i, (r, seat) in enumerate(zip(data.readings_deg, data.seats, strict=True))
    ]
    machine = CaptureMachine(settings, np.zeros(27), poses=poses)
    machine.seat = str(data.seats[-1])
    return machine


def captured(machine: CaptureMachine) -> list[CaptureEvent]:
    pose = machine.poses[-1]
    return [CaptureEvent(EventKind.CAPTURED, "captured", pose.timestamp_s, pose.seat, pose)]


@pytest.fixture(scope="module")
def seat_a(profile) -> PoseData:
    """Twenty poses in seat A spread over every joint's range."""
    return simulate_capture(profile, seats=["A"], n_per_seat=20, seed=3).data


def test_coverage_is_the_arc_the_readings_span_across_the_wrap():
    readings = np.zeros((3, 6))
    readings[:, 3] = [170.0, -170.0, 175.0]  # 20 deg through +-180, not 345
    readings[:, 4] = [-60.0, 0.0, 60.0]
    np.testing.assert_allclose(joint_coverage_deg(readings)[3:5], [20.0, 120.0])


def test_a_seat_where_joint_4_never_moved_gets_the_joint_4_prompt(seat_a):
    guide = Guide(GuidanceSettings(), None)
    assert guide(machine_with(seat_a), captured(machine_with(seat_a))) == []  # all joints swung
    frozen = seat_a.readings_deg.copy()
    frozen[:, 3] = 12.0
    machine = machine_with(PoseData(frozen, seat_a.seats))
    (prompt,) = guide(machine, captured(machine))
    assert prompt.kind is EventKind.PROMPT
    assert prompt.message == (
        "joint 4 has covered 0 deg in seat A; swing it through at least 180 deg"
    )
    assert prompt.instruction == {"op": "swing", "joint": 4, "range_deg": 180.0}
    assert guide(machine, captured(machine)) == []  # not again at the next pose


def test_the_joint_furthest_short_of_its_swing_is_named_first(seat_a):
    readings = seat_a.readings_deg.copy()
    readings[:, 4] = np.linspace(0.0, 100.0, len(readings))  # joint 5: 100 of 120 deg
    readings[:, 5] = np.linspace(0.0, 30.0, len(readings))  # joint 6: 30 of 180 deg
    machine = machine_with(PoseData(readings, seat_a.seats))
    (prompt,) = Guide(GuidanceSettings(), None)(machine, captured(machine))
    assert prompt.message.startswith("joint 6 has covered 30 deg in seat A")


def test_the_forecast_names_the_short_joint_whose_direction_helps_most(seat_a):
    readings = seat_a.readings_deg.copy()
    readings[:, 3] = 12.0  # joint 4 never moved: furthest short
    readings[:, 5] = np.linspace(0.0, 90.0, len(readings))  # joint 6: 90 of 180 deg

    def joint_6_helps(data: PoseData) -> Forecast:
        return Forecast(Predicted(9.0), {"A": 8.5}, None, {4: 8.8, 5: 8.9, 6: 6.5}, "A")

    guide = Guide(GuidanceSettings(repeat_after=0), joint_6_helps)
    machine = machine_with(PoseData(readings, seat_a.seats), poses_per_seat=25)
    try:
        first = guide(machine, captured(machine))  # no forecast yet: by coverage alone
        assert guide.worker is not None and guide.worker.wait_idle(10.0)
        first += guide(machine, [])  # the forecast, taken (now or by the call before)
        assert [e.kind for e in first] == [EventKind.PROMPT, EventKind.PREDICTION]
        prompt = guide(machine, captured(machine))[0]
    finally:
        guide.close()
    assert first[0].message.startswith("joint 4 has covered 0 deg")
    assert prompt.message == (
        "joint 6 has covered 90 deg in seat A; swing it through at least 180 deg "
        "(poses that way: predicted 6.5 um)"
    )


def run_forecast(guide: Guide, machine: CaptureMachine) -> list[CaptureEvent]:
    """One capture's forecast: submitted, finished on the worker, then judged."""
    events = guide(machine, captured(machine))
    assert guide.worker is not None and guide.worker.wait_idle(10.0)
    return events + guide(machine, [])


def falling(data: PoseData) -> Forecast:
    """A forecast that falls as 1/sqrt(N): 40 um at one pose."""
    worst = 40.0 / np.sqrt(len(data))
    return Forecast(Predicted(worst, 2.0 * worst), {s: worst for s in data.seat_names})


def test_the_target_ends_the_capture_once_every_seat_has_its_least(seat_a):
    guide = Guide(GuidanceSettings(target_um=10.0), falling)
    try:
        # 20 poses: 8.9 um < 10, but seat A has fewer than its 25: go on
        early = machine_with(seat_a, poses_per_seat=25, max_poses=100)
        assert all(e.kind is not EventKind.DONE for e in run_forecast(guide, early))
        assert early.state is not CaptureState.DONE
        machine = machine_with(seat_a, poses_per_seat=10, max_poses=100)
        events = run_forecast(guide, machine)
    finally:
        guide.close()
    assert events[-1].kind is EventKind.DONE and machine.state is CaptureState.DONE
    assert events[-1].message.startswith("target 10 um reached after 20 poses")


def test_with_a_bar_the_length_error_must_reach_the_target_too(seat_a):
    bar = (LengthReference("A", "B", 300.0),)
    guide = Guide(GuidanceSettings(target_um=10.0, lengths=bar), falling)
    try:
        machine = machine_with(seat_a, poses_per_seat=10, max_poses=100)
        events = run_forecast(guide, machine)  # point 8.9 um, length 17.9 um
    finally:
        guide.close()
    assert machine.state is not CaptureState.DONE
    assert [e.kind for e in events] == [EventKind.PREDICTION]
    assert "worst length error 17.9 um" in events[0].message


def test_poses_beyond_the_ceiling_are_said_once_with_the_range(seat_a):
    def flat(data: PoseData) -> Forecast:
        return Forecast(Predicted(30.0), {"A": 30.0})

    guide = Guide(GuidanceSettings(target_um=5.0), flat)
    try:
        machine = machine_with(seat_a, poses_per_seat=10, max_poses=60)
        first = run_forecast(guide, machine)
        again = run_forecast(guide, machine)
    finally:
        guide.close()
    (said,) = [e for e in first if "of at most 60" in e.message]
    # 20 poses at 30 um: 20 (30 / 5)^2 = 720 by 1/sqrt(N); the capture may stop at 20
    assert said.message.startswith("target 5 um: poses needed: 20 to about 720 of at most 60")
    assert "out of reach" not in said.message  # the low end is within the ceiling
    assert not any("at most 60" in e.message for e in again)
    assert guide.needed == PosesNeeded(20, 720)


def test_the_poses_needed_range_starts_at_the_plan_and_names_the_seats_to_come():
    # 60 poses in A, B, C of a 4-seat plan of 20 each at 56 um against 8 um: the 1/sqrt(N)
    # figure knows nothing of D (bench/poses_needed.py: 5.6 to 9.6 times too high there)
    counts = {"A": 20, "B": 20, "C": 20}
    needed = poses_needed(56.0, 8.0, counts, ("A", "B", "C", "D"), 20)
    assert needed == PosesNeeded(80, 2940, ("D",))
    assert needed_text(needed) == "poses needed: 80 to about 2940 (D not in the forecast yet)"
    reached = poses_needed(7.0, 8.0, {"A": 50, "B": 30}, ("A", "B"), 20)
    assert needed_text(reached) == "poses needed: 80"  # the target is beaten already


def test_a_seat_that_pays_off_less_sends_the_probe_to_the_far_end_of_the_bar(profile):
    data = simulate_capture(profile, seats=["B", "A"], n_per_seat=12, seed=4).data

    def b_helps(data: PoseData) -> Forecast:
        return Forecast(Predicted(8.0, 9.0), {"A": 8.9, "B": 6.0})

    bar = (LengthReference("A", "B", 300.0),)
    guide = Guide(GuidanceSettings(stay_poses=2, lengths=bar), b_helps)
    try:
        before = machine_with(data.subset(np.arange(22)), poses_per_seat=10, max_poses=100)
        assert not any(e.instruction for e in run_forecast(guide, before))  # just arrived
        machine = machine_with(data, poses_per_seat=10, max_poses=100)
        events = run_forecast(guide, machine)
    finally:
        guide.close()
    (advice,) = [e for e in events if e.instruction]
    assert advice.instruction == {"op": "seat", "seat": "B"}
    assert "seat A pays off less now" in advice.message
    assert "the far end of the bar A-B, seat B" in advice.message


def test_duplicates_in_a_row_ask_for_new_poses(seat_a):
    machine = machine_with(seat_a)
    dup = CaptureEvent(EventKind.DUPLICATE, "duplicate rejected", 1.0, "A")
    guide = Guide(GuidanceSettings(), None)
    assert guide(machine, [dup]) == []
    (prompt,) = guide(machine, [dup])
    assert prompt.instruction == {"op": "vary"}


def test_the_forecast_runs_on_a_worker_and_never_blocks_the_reading_loop(seat_a):
    release = threading.Event()

    def slow(data: PoseData) -> Forecast:
        release.wait(10.0)
        return Forecast(Predicted(5.0), {"A": 5.0})

    guide = Guide(GuidanceSettings(), slow)
    machine = machine_with(seat_a, poses_per_seat=25)
    try:
        guide(machine, captured(machine))  # returns while the forecast waits
        assert guide(machine, []) == [] and guide.updates == []
        release.set()
        assert guide.worker is not None and guide.worker.wait_idle(10.0)
        (prediction,) = guide(machine, [])
    finally:
        release.set()
        guide.close()
    assert prediction.kind is EventKind.PREDICTION
    assert prediction.message.startswith("predicted worst point error 5.0 um (upper bounds, 95 %)")
    assert prediction.figures is not None
    assert prediction.figures["worst_point_um"] == 5.0 and prediction.figures["target_um"] is None
    assert f"({prediction.figures['poses']} poses;" in prediction.message


FAST = ["--sim-move-s", "0.1", "--sim-hold-s", "0.2", "--sim-transit-s", "0.4", "--hold-s", "0.1"]


def test_a_guided_simulated_capture_stops_at_its_target(tmp_path, capsys):
    journal = tmp_path / "session.json"
    argv = ["acquire", "--simulate", *FAST, "--seats", "A,B", "--poses-per-seat", "12"]
    # the stop waits for a forecast (seconds on a loaded machine) while poses keep coming
    argv += ["--target-um", "500", "--max-poses", "150", "--journal", str(journal)]
    assert cli.main([*argv, "--events", "json"]) == 0
    out, err = capsys.readouterr()
    assert "target 500 um reached" in err and "forecast updates" in err
    predictions = [e for e in map(json.loads, out.splitlines()) if e["event"] == "prediction"]
    assert predictions  # each carries the figures its message states
    for event in predictions:
        assert event["target_um"] == 500
        assert f"worst point error {event['worst_point_um']:.1f} um" in event["message"]
        assert f"({event['poses']} poses; update {event['update_ms']} ms)" in event["message"]
    done = read_journal(journal)
    assert 24 <= len(done.poses) < 150
    guidance = done.runs[-1]["guidance"]
    assert guidance["reached"] and guidance["worst_point_um"] < 500


def test_the_warm_forecast_agrees_with_a_cold_one_of_the_same_poses(profile):
    """Following pose by pose (least squares from the previous fit, the what-ifs' rows added
    to one normal matrix) gives a cold forecast's figures within 2 % (docs/tui.md)."""
    bars = (LengthReference("A", "B", 300.0),)
    sim = simulate_capture(
        profile, seats=["A", "B"], n_per_seat=40, seed=3, lengths_mm={("A", "B"): 300.0}
    )
    order = np.concatenate([np.flatnonzero(sim.data.seats == s) for s in ("A", "B")])

    def first(n: int) -> PoseData:
        return PoseData(sim.data.readings_deg[order[:n]], sim.data.seats[order[:n]])

    live = LiveForecast(profile, bars)
    live(first(60))  # cold
    for n in range(65, 81, 5):
        warm = live(first(n))
    cold = forecast_poses(profile, bars, first(80))
    assert warm.prediction.worst_length_um is not None
    pairs = [
        (warm.prediction.worst_point_um, cold.prediction.worst_point_um),
        (warm.prediction.worst_length_um, cold.prediction.worst_length_um),
        *((warm.what_if_um[s], cold.what_if_um[s]) for s in cold.what_if_um),
        *((warm.joint_what_if_um[j], cold.joint_what_if_um[j]) for j in cold.joint_what_if_um),
    ]
    assert set(warm.joint_what_if_um) == set(cold.joint_what_if_um) == {4, 5, 6}
    warm_um, cold_um = np.array(pairs).T
    np.testing.assert_allclose(warm_um, cold_um, rtol=0.02)
    np.testing.assert_allclose(warm.parameters, cold.parameters, atol=1e-4)
