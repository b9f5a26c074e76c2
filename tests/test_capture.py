"""The capture state machine, fed synthetic samples: no I/O, no clock."""

from __future__ import annotations

import numpy as np
import pytest
from capture_helpers import OK6, RATE_HZ, sample, seats_fixture  # noqa: F401 - fixture

from armcal.acquisition.capture import (
    CaptureMachine,
    CaptureSettings,
    CaptureState,
    joint_distance_deg,
)
from armcal.acquisition.capture_events import EventKind
from armcal.acquisition.tip_spread import MIN_POSES, off_spread
from armcal.base.errors import ConfigError
from armcal.calib.kinematics import tip_points
from armcal.calib.metrics import seat_statistics
from armcal.calib.posedata import PoseData
from armcal.drivers.base import EncoderStatus, FaultEvent
from armcal.sim_fixtures.arm import (
    NO_NOISE,
    seat_points,
    simulate_capture,
    solve_readings,
    true_parameters,
)
from armcal.sim_fixtures.motion import OperatorMotion


class Operator:
    """Feeds a machine: holds, moves, samples with a fault; records every event."""

    def __init__(self, machine: CaptureMachine) -> None:
        self.machine = machine
        self.t_s = 1000.0
        self.events = []
        self.pose = None

    def feed(self, s):
        self.events += self.machine.feed(s)

    def hold(self, angles, duration_s=0.3, jitter_deg=0.0, **kw):
        rng = np.random.default_rng(0)
        for _ in range(int(duration_s * RATE_HZ) + 1):
            noise = rng.uniform(-jitter_deg / 2, jitter_deg / 2, 6)
            self.feed(sample(self.t_s, np.asarray(angles) + noise, **kw))
            self.t_s += 1 / RATE_HZ
        self.pose = np.asarray(angles, float)

    def move(self, to, steps=20):
        start = self.pose if self.pose is not None else np.asarray(to, float)
        for s in np.linspace(0, 1, steps)[1:-1]:
            self.feed(sample(self.t_s, start + (np.asarray(to) - start) * s))
            self.t_s += 1 / RATE_HZ

    def visit(self, angles, **kw):
        self.move(angles)
        self.hold(angles, **kw)

    def kinds(self):
        return [e.kind for e in self.events]


def machine_for(profile, **settings):
    base = {"seats": ("A", "B"), "poses_per_seat": 3, "hold_s": 0.2, "auto_seat": True}
    return CaptureMachine(CaptureSettings(**(base | settings)), profile.nominal)


def test_a_still_pose_is_captured_after_the_hold_time_as_the_window_mean(profile, seats):
    op = Operator(machine_for(profile))
    assert op.machine.state is CaptureState.MOVING
    op.hold(seats["A"][0], duration_s=0.15, jitter_deg=0.001)
    assert op.machine.state is CaptureState.HOLDING and EventKind.CAPTURED not in op.kinds()
    op.hold(seats["A"][0], duration_s=0.1, jitter_deg=0.001)
    (captured,) = [e for e in op.events if e.kind is EventKind.CAPTURED]
    assert captured.message == "captured 1/3 in seat A" and captured.seat == "A"
    pose = captured.pose
    np.testing.assert_allclose(pose.readings_deg, seats["A"][0], atol=0.0005)
    assert pose.stillness.window_s >= 0.2 and max(pose.stillness.span_deg) <= 0.002
    assert op.machine.state is CaptureState.MOVE_AWAY


def test_jitter_beyond_the_tolerance_is_not_still(profile, seats):
    op = Operator(machine_for(profile))
    op.hold(seats["A"][0], duration_s=1.0, jitter_deg=0.01)
    assert EventKind.CAPTURED not in op.kinds()


@pytest.mark.parametrize(
    "spoiler",
    [
        {"status": (EncoderStatus.RECOVERED, *OK6[1:])},
        {"events": (FaultEvent(0.0, "EncoderTimeoutError", "joint 4 silent", 4, 4),)},
        {"poll_s": 0.08},
    ],
    ids=["status", "fault-event", "slow-poll"],
)
def test_an_untrusted_sample_restarts_the_window(profile, seats, spoiler):
    op = Operator(machine_for(profile))
    op.hold(seats["A"][0], duration_s=0.15)
    op.feed(sample(op.t_s, seats["A"][0], **spoiler))
    op.t_s += 0.01
    op.hold(seats["A"][0], duration_s=0.15)
    assert EventKind.CAPTURED not in op.kinds()  # 0.31 s still in all, but not in one window
    op.hold(seats["A"][0], duration_s=0.1)
    assert EventKind.CAPTURED in op.kinds()


def test_a_gap_between_samples_restarts_the_window(profile, seats):
    op = Operator(machine_for(profile))
    op.hold(seats["A"][0], duration_s=0.1)
    op.t_s += 0.2
    op.hold(seats["A"][0], duration_s=0.15)
    assert EventKind.CAPTURED not in op.kinds()


def test_the_arm_must_move_away_and_a_near_pose_is_a_duplicate(profile, seats):
    op = Operator(machine_for(profile))
    pose = seats["A"][0]
    op.hold(pose, duration_s=1.5)  # held long: still one capture
    op.visit(pose + np.array([0, 0, 0, 0, 0, 2.0]))  # within 5 deg: the next window never armed
    assert op.kinds().count(EventKind.CAPTURED) == 1 and op.machine.state is CaptureState.MOVE_AWAY
    op.visit(seats["A"][1])
    op.visit(pose + np.array([0, 0, 0, 3.0, 0, 0]))  # back near pose 1
    (rejected,) = [e for e in op.events if e.kind is EventKind.DUPLICATE]
    assert rejected.rejection.nearest == 0 and rejected.rejection.distance_deg == pytest.approx(3)
    assert "duplicate rejected" in rejected.message and op.machine.duplicates == 1
    assert op.machine.counts() == {"A": 2, "B": 0}


def test_auto_seat_recognition_visits_a_then_b(profile, seats):
    op = Operator(machine_for(profile))
    for pose in seats["A"][:3]:
        op.visit(pose)
    assert op.events[-1].kind is EventKind.PROMPT and "seat the probe in B" in op.events[-1].message
    op.visit(seats["A"][3])  # still in A, which is full
    assert op.events[-1].kind is EventKind.SEAT_FULL and op.machine.seat == "B"
    for pose in seats["B"][:3]:
        op.visit(pose)
    assert op.machine.state is CaptureState.DONE and op.events[-1].kind is EventKind.DONE
    assert op.machine.counts() == {"A": 3, "B": 3}
    assert [p.seat for p in op.machine.poses] == ["A"] * 3 + ["B"] * 3


def test_auto_seat_recognises_a_known_seat_out_of_order(profile, seats):
    op = Operator(machine_for(profile))
    op.visit(seats["A"][0])
    op.visit(seats["B"][0])  # far from A: the next seat not yet started
    op.visit(seats["A"][1])  # near A's mean: back in A
    assert [p.seat for p in op.machine.poses] == ["A", "B", "A"]
    assert op.kinds().count(EventKind.SEAT_CHANGED) == 2


def test_manual_seats_wait_for_the_operator_and_refuse_an_off_seat_pose(profile, seats):
    op = Operator(machine_for(profile, auto_seat=False, poses_per_seat=2))
    assert op.machine.state is CaptureState.WAIT_SEAT
    assert "then confirm" in op.machine.begin(0.0)[0].message
    op.visit(seats["A"][0])
    assert not op.machine.poses  # not confirmed yet
    op.events += op.machine.confirm_seat(op.t_s)
    op.visit(seats["A"][1])
    op.visit(seats["B"][0])
    assert op.events[-1].kind is EventKind.OFF_SEAT and "mm from seat A" in op.events[-1].message
    op.visit(seats["A"][2])
    assert op.machine.state is CaptureState.WAIT_SEAT and op.machine.seat == "B"
    op.events += op.machine.confirm_seat(op.t_s)
    op.visit(seats["A"][3])
    assert op.events[-1].kind is EventKind.OFF_SEAT and "in seat A, not B" in op.events[-1].message
    op.events += op.machine.select_seat("A", op.t_s)
    assert op.machine.state is CaptureState.MOVING
    op.events += op.machine.next_seat(op.t_s)
    assert op.machine.seat == "B"
    with pytest.raises(ConfigError, match="no seat 'Z'"):
        op.machine.select_seat("Z", op.t_s)


def test_live_error_and_seat_f(profile, seats):
    op = Operator(machine_for(profile, poses_per_seat=8))
    assert op.machine.progress().live_error_mm is None
    for pose in seats["A"][:4]:
        op.visit(pose)
    op.move(seats["A"][5])
    progress = op.machine.progress()
    tips = tip_points(profile.nominal, seats["A"][:4])[0]
    here = tip_points(profile.nominal, np.array([progress.angles_deg]))[0, 0]
    assert progress.live_error_mm == pytest.approx(np.linalg.norm(here - tips.mean(axis=0)))
    expected = seat_statistics(profile.nominal, PoseData(seats["A"][:4], np.array(["A"] * 4)))
    assert progress.seat_f_mm == pytest.approx(expected[0].objective_mm)
    assert progress.counts == {"A": 4, "B": 0} and progress.seat == "A"


def test_faults_are_shown_once_per_kind_and_joint_in_a_while(profile):
    machine = machine_for(profile)
    fault = FaultEvent(10.0, "EncoderTimeoutError", "joint 4 silent", joint=4)
    assert machine.fault(fault)[0].message == "fault: joint 4 silent"
    assert machine.fault(FaultEvent(11.0, "EncoderTimeoutError", "again", joint=4)) == []
    assert machine.fault(FaultEvent(9.0, "EncoderTimeoutError", "delivered late", joint=4)) == []
    assert machine.fault(FaultEvent(11.0, "FrameError", "crc", joint=4))
    assert machine.fault(FaultEvent(13.5, "EncoderTimeoutError", "later", joint=4))
    assert machine.faults == 5


def test_a_machine_resumes_from_captured_poses(profile, seats):
    first = Operator(machine_for(profile))
    for pose in seats["A"][:3]:
        first.visit(pose)
    resumed = machine_for(profile)
    resumed.__init__(resumed.settings, profile.nominal, poses=first.machine.poses, duplicates=2)
    assert resumed.counts() == {"A": 3, "B": 0} and resumed.seat == "B"
    assert "seat the probe in B" in resumed.begin(0.0)[0].message
    done = CaptureMachine(
        CaptureSettings(seats=("A",), poses_per_seat=3), profile.nominal, poses=first.machine.poses
    )
    assert done.state is CaptureState.DONE and done.begin(0.0)[0].kind is EventKind.DONE


def test_settings_are_validated_and_round_trip():
    settings = CaptureSettings(seats=("A", "B"), poses_per_seat=5, auto_seat=True)
    assert CaptureSettings.from_dict(settings.to_dict()) == settings
    for bad in ({"seats": ()}, {"seats": ("A", "A")}, {"poses_per_seat": 0}, {"hold_s": -1.0}):
        with pytest.raises(ConfigError):
            CaptureSettings(**bad)
    with pytest.raises(ConfigError, match="unknown capture setting"):
        CaptureSettings.from_dict({"hold": 1})


def test_joint_distance_wraps_at_180():
    assert joint_distance_deg(np.full(6, 179.0), np.full(6, -179.0)) == pytest.approx(2 * 6**0.5)


def test_a_seat_chosen_before_the_probe_moves_waits_for_the_confirmation(profile, seats):
    op = Operator(machine_for(profile, auto_seat=False, poses_per_seat=2))
    op.events += op.machine.confirm_seat(op.t_s)
    op.visit(seats["A"][0])
    op.events += op.machine.next_seat(op.t_s, seated=False)  # the key, then the probe moves
    assert op.machine.state is CaptureState.WAIT_SEAT and op.machine.seat == "B"
    assert op.events[-1].message == "seat the probe in B, then confirm"
    op.visit(seats["A"][1])  # still in A: recorded neither as A nor as B
    assert op.machine.counts() == {"A": 1, "B": 0}
    op.events += op.machine.select_seat("A", op.t_s, seated=False)
    op.events += op.machine.confirm_seat(op.t_s)
    op.visit(seats["A"][1])
    assert op.machine.counts() == {"A": 2, "B": 0}


def test_undo_takes_the_latest_pose_back_and_the_arm_must_move_away(profile, seats):
    op = Operator(machine_for(profile, poses_per_seat=3))
    for pose in seats["A"][:2]:
        op.visit(pose)
    latest = op.machine.poses[-1]
    undo = op.machine.undo_last(op.t_s)
    assert [e.kind for e in undo] == [EventKind.UNDONE] and undo[0].undone == latest
    assert undo[0].message == "pose undone: seat A back to 1/3"
    assert op.machine.counts() == {"A": 1, "B": 0}
    assert op.machine.progress().seat_f_mm is None  # one pose left: no F yet
    op.hold(seats["A"][1])  # still where the undone pose was: not captured again
    assert op.machine.counts() == {"A": 1, "B": 0}
    op.visit(seats["A"][2])
    assert op.machine.counts() == {"A": 2, "B": 0}


def test_undo_of_a_seat_completing_pose_goes_back_to_that_seat(profile, seats):
    op = Operator(machine_for(profile, auto_seat=False, poses_per_seat=2))
    op.events += op.machine.confirm_seat(op.t_s)
    for pose in seats["A"][:2]:
        op.visit(pose)
    assert op.machine.seat == "B" and op.machine.state is CaptureState.WAIT_SEAT
    undo = op.machine.undo_last(op.t_s)
    assert op.machine.seat == "A" and op.machine.state is CaptureState.WAIT_SEAT
    assert undo[-1].message == "seat the probe in A (1/2 captured), then confirm"
    assert op.machine.undo_last(op.t_s)[0].undone.seat == "A"
    assert op.machine.undo_last(op.t_s) == []  # nothing left to take back


def test_progress_gives_the_seats_pace_and_time_left(profile, seats):
    op = Operator(machine_for(profile, poses_per_seat=8))
    op.visit(seats["A"][0])
    assert op.machine.progress().poses_per_min is None
    for pose in seats["A"][1:4]:
        op.visit(pose)
    times = [p.timestamp_s for p in op.machine.poses]
    progress = op.machine.progress()
    per_s = 3 / (times[-1] - times[0])
    assert progress.poses_per_min == pytest.approx(60 * per_s)
    assert progress.time_left_s == pytest.approx(4 / per_s)
    assert progress.sample_s == pytest.approx(op.t_s - 1 / RATE_HZ)


@pytest.fixture(scope="module")
def slipped(profile):
    """Nine noise-free poses in seat A, and one whose true tip sits 0.9 mm out of the cone."""
    capture = simulate_capture(profile, seats=["A"], n_per_seat=9, seed=3, noise=NO_NOISE)
    target = capture.seat_points_mm["A"] + np.array([[0.0, 0.9, 0.0]] * 8)
    found = solve_readings(capture.truth, target, np.random.default_rng(1))
    return capture, found[~np.isnan(found).any(axis=1)][0]


def test_a_pose_far_outside_the_seats_spread_is_rejected_and_journaled(profile, slipped):
    capture, bad = slipped
    settings = CaptureSettings(seats=("A",), poses_per_seat=9, hold_s=0.2, auto_seat=True)
    machine = CaptureMachine(settings, profile.nominal, display_params=capture.truth)
    op = Operator(machine)
    for reading in capture.data.readings_deg[:MIN_POSES]:
        op.visit(reading)
    op.events.clear()
    op.visit(bad)
    outlier, prompt = op.events[-2:]
    assert outlier.kind is EventKind.OUTLIER and prompt.kind is EventKind.PROMPT
    assert outlier.message == (
        "rejected: tip 0.90 mm from the mean of the seat's 8 poses in a similar configuration, "
        "beyond the 0.05 mm they allow: is the probe seated?"
    )
    assert prompt.message == "re-seat the probe in A, then move to the next pose"
    assert outlier.rejection.kind == "outlier" and outlier.rejection.nearest is None
    assert machine.counts() == {"A": MIN_POSES} and machine.state is CaptureState.MOVE_AWAY
    op.visit(capture.data.readings_deg[MIN_POSES])  # the next good pose is captured
    assert machine.counts() == {"A": MIN_POSES + 1}


def test_the_seats_spread_needs_enough_poses_and_nominal_tips_are_judged_loosely(profile, slipped):
    capture, bad = slipped
    readings = capture.data.readings_deg
    assert off_spread(capture.truth, readings[: MIN_POSES - 1], bad, calibrated=True) is None
    following = readings[MIN_POSES]
    assert off_spread(capture.truth, readings[:MIN_POSES], following, calibrated=True) is None
    # nominal tips spread by the arm's systematic error (mm): 0.9 mm is inside that spread
    assert off_spread(profile.nominal, readings[:MIN_POSES], bad) is None


@pytest.fixture(scope="module")
def two_reaches(profile):
    """Seat B of a 300 mm bar reached by two operators of the true arm: seed 0 holds the arm in
    one configuration (joint 2 near +157 deg), seed 40 in another (near -48 deg), where the
    nominal tips lie about 3.9 mm away (the stall of issue 18)."""
    truth = true_parameters(profile, 0)
    seat_b = seat_points(["A", "B"], {("A", "B"): 300.0})["B"]
    first = OperatorMotion(truth, seat_b, seed=0, keyframes=25)._keys
    second = OperatorMotion(truth, seat_b, seed=40, keyframes=25)._keys
    return first, second


def test_good_poses_of_a_configuration_not_seen_are_not_judged_by_the_nominal_spread(
    profile, two_reaches
):
    first, second = two_reaches
    assert abs(first[0, 1] - second[0, 1]) > 90  # truly another configuration
    assert [off_spread(profile.nominal, first, r) for r in second] == [None] * len(second)
    # against comparable poses a slip of the probe is still caught
    slipped = first[-1].copy()
    slipped[3] += 3.0  # the wrist turned 3 deg with the shoulder and elbow where they were
    assert off_spread(profile.nominal, first[:-1], slipped) is not None


def test_a_check_that_rejects_pose_after_pose_is_turned_off_and_says_why(profile):
    capture = simulate_capture(profile, seats=["A"], n_per_seat=12, seed=3, noise=NO_NOISE)
    target = capture.seat_points_mm["A"] + np.array([[0.0, 0.9, 0.0]] * 40)
    found = solve_readings(capture.truth, target, np.random.default_rng(5))
    slipped = found[~np.isnan(found).any(axis=1)][:8]
    settings = CaptureSettings(seats=("A",), poses_per_seat=40, hold_s=0.2, auto_seat=True)
    op = Operator(CaptureMachine(settings, profile.nominal, display_params=capture.truth))
    for reading in capture.data.readings_deg:
        op.visit(reading)
    op.events.clear()
    for reading in slipped:
        op.visit(reading)
    outliers = [e for e in op.events if e.kind is EventKind.OUTLIER]
    # 12 poses: 2 + 10 % of 12 rejections at most, then the check is off and the operator told
    assert len(outliers) == 3
    (told,) = [e for e in op.events if "spread check is off for seat A" in e.message]
    assert told.message.startswith("4 poses in seat A lay outside its spread (the latest: tip ")
    assert "re-seat it and undo the poses taken since" in told.message
    assert op.machine.counts()["A"] == 12 + len(slipped) - 3


def test_no_pose_for_a_minute_is_said_with_what_stood_in_the_way(profile, seats):
    op = Operator(machine_for(profile, seats=("A",), poses_per_seat=5))
    op.visit(seats["A"][0])
    op.visit(seats["A"][1])
    op.events.clear()
    for i in range(250):  # the same two poses again and again: duplicates, for over 60 s
        op.visit(seats["A"][i % 2])
    (stalled, *more) = [e for e in op.events if e.kind is EventKind.STALLED]
    assert stalled.message.startswith("no pose captured for 60 s in seat A (")
    assert " duplicates)" in stalled.message and "--min-separation-deg 5" in stalled.message
    assert len(more) <= 2  # said once a minute, not at every sample
    op.events.clear()
    for _ in range(450):  # held where it is: not moved away from the latest pose
        op.hold(seats["A"][1])
    stalled = [e for e in op.events if e.kind is EventKind.STALLED][-1]
    stayed = "(the arm stayed within 5 deg of the latest pose): move on to the next"
    assert stayed in stalled.message


def test_samples_too_far_apart_for_max_gap_are_said_at_once(profile, seats):
    op = Operator(machine_for(profile, seats=("A",), max_gap_s=0.001))
    op.hold(seats["A"][0], duration_s=1.0)
    (warning,) = [e for e in op.events if e.kind is EventKind.STALLED]
    assert warning.message.startswith("samples come every 0.01 s, more than --max-gap-s 0.001")
    assert op.machine.counts()["A"] == 0


def test_a_resumed_session_tells_the_operator_so(profile, seats):
    first = machine_for(profile)
    op = Operator(first)
    op.visit(seats["A"][0])
    resumed = CaptureMachine(first.settings, profile.nominal, poses=first.poses)
    (prompt,) = resumed.begin(2000.0)
    assert prompt.instruction == {"op": "seat", "seat": "A", "resumed": 1}
    assert machine_for(profile).begin(0.0)[0].instruction == {"op": "seat", "seat": "A"}
