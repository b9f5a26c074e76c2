"""The stillness rule both captures share, fed synthetic samples at injected times."""

from __future__ import annotations

import numpy as np
import pytest
from capture_helpers import OK6, sample

from armcal.acquisition.stillness import Hold, StillnessDetector
from armcal.drivers.base import EncoderStatus, FaultEvent

POSE = np.array([10.0, -20.0, 30.0, 40.0, -50.0, 60.0])
STEP_S = 1 / 64  # exact in binary: 16 steps are hold_s


def detector(**kw) -> StillnessDetector:
    rules = {"still_tol_deg": 0.002, "hold_s": 0.25, "max_gap_s": 0.1, "max_poll_s": 0.05}
    return StillnessDetector(**(rules | kw))


def hold(still: StillnessDetector, n: int, *, t0_s: float = 0.0, jitter_deg: float = 0.0):
    """What each of ``n`` samples of a pose held ``STEP_S`` apart did."""
    rng = np.random.default_rng(1)
    noise = rng.uniform(-jitter_deg / 2, jitter_deg / 2, (n, 6))
    return [still.feed(sample(t0_s + i * STEP_S, POSE + noise[i])) for i in range(n)]


def test_a_pose_held_within_the_tolerance_for_hold_s_is_held_as_the_window_mean():
    still = detector()
    seen = hold(still, 17, jitter_deg=0.0019)
    assert seen[0] is Hold.BROKEN  # the first sample starts the window
    assert set(seen[1:16]) == {Hold.STILL}  # 15/64 s: not yet
    assert seen[16] is Hold.HELD
    window = still.take()
    assert window.samples == 17 and window.duration_s == 0.25
    np.testing.assert_allclose(window.mean_deg, POSE, atol=0.001)
    assert max(window.span_deg) <= 0.002
    assert still.window is None  # taken: the next pose needs a window of its own


def test_a_joint_moving_beyond_the_tolerance_restarts_the_window_at_that_sample():
    still = detector()
    hold(still, 10)
    moved = POSE + np.array([0, 0, 0.003, 0, 0, 0])
    assert still.feed(sample(0.2, moved)) is Hold.BROKEN
    assert still.window is not None and still.window.start_s == 0.2
    np.testing.assert_array_equal(still.window.mean_deg, moved)


def test_a_gap_over_max_gap_s_or_a_clock_running_back_restarts_the_window():
    still = detector()
    hold(still, 10)
    assert still.feed(sample(9 * STEP_S + 0.11, POSE)) is Hold.BROKEN
    hold(still, 10, t0_s=1.0)
    assert still.feed(sample(0.5, POSE)) is Hold.BROKEN
    assert still.window.start_s == 0.5


def test_a_faulted_or_flagged_sample_or_a_slow_poll_is_never_part_of_a_window():
    fault = FaultEvent(0.1, "late", "joint 3 late", joint=3)
    late = (EncoderStatus.HEARTBEAT_LATE, *OK6[1:])
    for bad in (
        sample(0.1, POSE, events=(fault,)),
        sample(0.1, POSE, status=late),
        sample(0.1, POSE, poll_s=0.06),
    ):
        still = detector()
        hold(still, 10)
        assert not still.trusts(bad)
        assert still.feed(bad) is Hold.BROKEN and still.window is None
    still = detector()
    assert still.feed(sample(0.1, POSE, poll_s=0.04)) is Hold.BROKEN  # trusted: a window starts
    assert still.window is not None and still.window.max_poll_s == pytest.approx(0.04)


def test_without_max_poll_s_the_polls_are_not_judged():
    still = detector(max_poll_s=None)
    seen = [still.feed(sample(i * STEP_S, POSE, poll_s=0.2)) for i in range(17)]
    assert seen[-1] is Hold.HELD


def test_restart_forgets_the_window():
    still = detector()
    hold(still, 10)
    still.restart()
    assert still.window is None
    assert hold(still, 1, t0_s=0.2) == [Hold.BROKEN]
