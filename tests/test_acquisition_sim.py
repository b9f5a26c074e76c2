"""The multi-seat simulated operator: in the cone while holding, out of it in transit."""

from __future__ import annotations

import numpy as np
import pytest

from armcal.calib.kinematics import tip_points
from armcal.sim_fixtures.arm import seat_points
from armcal.sim_fixtures.motion import multi_seat_motion, operator_motion


def test_the_operator_holds_in_each_seat_and_lifts_the_probe_between_them():
    lengths = {("A", "B"): 300.0}
    motion, truth = multi_seat_motion(
        ["A", "B"], seed=2, lengths_mm=lengths, keyframes=3, move_s=0.5, hold_s=0.5, transit_s=1.0
    )
    points = seat_points(["A", "B"], lengths)
    assert np.linalg.norm(points["B"] - points["A"]) == pytest.approx(300.0)
    per_seat_s = 3 * 0.5 + 2 * 0.5 + 1.0
    assert motion.period_s == 2 * per_seat_s
    for seat, start_s in (("A", 0.0), ("B", per_seat_s)):
        holds = [start_s + k + 0.25 for k in range(3)]  # the middle of each hold
        tips = tip_points(truth, np.array([motion(t) for t in holds]))[0]
        np.testing.assert_allclose(tips, np.repeat(points[seat][None], 3, 0), atol=1e-6)
        moves = [start_s + k + 0.75 for k in range(2)]  # between holds: still in the cone
        tips = tip_points(truth, np.array([motion(t) for t in moves]))[0]
        assert np.linalg.norm(tips - points[seat], axis=1).max() < 0.5
    transit = tip_points(truth, motion(per_seat_s - 0.5)[None])[0, 0]
    assert min(np.linalg.norm(transit - p) for p in points.values()) > 20.0
    np.testing.assert_allclose(motion(0.1), motion(0.1 + motion.period_s))


def test_the_single_seat_operator_still_works():
    assert operator_motion(0)(1.0).shape == (6,)
