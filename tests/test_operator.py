"""The simulated operator follows the prompts' instructions; the listener hands them over."""

from __future__ import annotations

import numpy as np
import pytest
from encoder_helpers import no_leaks  # noqa: F401 - autouse

from armcal.acquisition.capture_events import CaptureEvent, EventKind
from armcal.acquisition.guidance import joint_coverage_deg
from armcal.acquisition.operator import InstructionListener
from armcal.calib.kinematics import tip_points
from armcal.sim_fixtures.arm import SEAT_POINTS_MM
from armcal.sim_fixtures.motion import multi_seat_motion

MOVE_S, HOLD_S, TRANSIT_S = 0.25, 0.35, 1.0


@pytest.fixture
def operator():
    return multi_seat_motion(
        ["A", "B"], keyframes=16, move_s=MOVE_S, hold_s=HOLD_S, transit_s=TRANSIT_S
    )


def holds_after(motion, t0_s: float, lead_s: float, count: int) -> np.ndarray:
    """The readings at the middle of each of the ``count`` holds after an instruction at t0."""
    period_s = MOVE_S + HOLD_S
    return np.array([motion(t0_s + lead_s + k * period_s + HOLD_S / 2) for k in range(count)])


def test_the_operator_goes_to_the_seat_it_is_told(operator):
    motion, truth = operator
    motion(3.0)
    assert motion.seat == "A"
    motion.instruct({"op": "seat", "seat": "B"})
    assert motion.seat == "B"
    tips = tip_points(truth, holds_after(motion, 3.0, TRANSIT_S, 12))[0]
    np.testing.assert_allclose(tips, np.repeat([SEAT_POINTS_MM["B"]], 12, axis=0), atol=1e-6)


def test_the_operator_swings_the_joint_it_is_told_through_the_range(operator):
    motion, truth = operator
    before = holds_after(motion, 0.0, 0.0, 3)
    motion(2.0)
    motion.instruct({"op": "swing", "joint": 4, "range_deg": 180})
    holds = holds_after(motion, 2.0, 2 * MOVE_S, 16)
    assert joint_coverage_deg(holds)[3] >= 160.0 > joint_coverage_deg(before)[3]
    tips = tip_points(truth, holds)[0]
    np.testing.assert_allclose(tips, np.repeat([SEAT_POINTS_MM["A"]], 16, axis=0), atol=1e-6)


def test_instructions_it_cannot_follow_change_nothing(operator):
    motion, _ = operator
    motion(1.0)
    expected = [motion(t) for t in (1.5, 4.0, 9.0)]
    for instruction in ({"op": "seat", "seat": "Q"}, {"op": "seat", "seat": "A"}, {"op": "dance"}):
        motion.instruct(instruction)
    np.testing.assert_array_equal([motion(t) for t in (1.5, 4.0, 9.0)], expected)


def test_the_listener_hands_each_instruction_over_in_order():
    told = []
    listener = InstructionListener(told.append)
    seat = CaptureEvent(EventKind.PROMPT, "seat B", 0.0, "B", instruction={"op": "seat"})
    plain = CaptureEvent(EventKind.CAPTURED, "captured", 0.0, "A")
    swing = CaptureEvent(EventKind.PROMPT, "swing", 0.0, "A", instruction={"op": "swing"})
    listener(None, [seat, plain])  # type: ignore[arg-type] - progress is not read
    listener(None, [swing])  # type: ignore[arg-type]
    listener.close()
    assert told == [{"op": "seat"}, {"op": "swing"}] and listener.delivered == 2
