"""A seat's live spread check rejects a tip far off its seat's, and turns itself off before it
can stall a capture."""

from __future__ import annotations

import numpy as np

from armcal.acquisition.tip_spread import MIN_POSES, OUTLIER_SLACK, SpreadCheck
from armcal.sim_fixtures.arm import NO_NOISE, simulate_capture


def test_outliers_are_rejected_until_more_than_a_seated_probe_gives_then_the_check_is_off(
    profile,
):
    sim = simulate_capture(profile, seats=["A"], n_per_seat=MIN_POSES + 1, seed=4, noise=NO_NOISE)
    seat, lifted = sim.data.readings_deg[:MIN_POSES], sim.data.readings_deg[MIN_POSES].copy()
    lifted[1] += 0.2  # a pose of the seat, its shoulder reading 0.2 deg off: mm at the tip
    check = SpreadCheck(["A"])
    judge = {"calibrated": True}
    assert check.judge("A", sim.truth, seat, sim.data.readings_deg[MIN_POSES], **judge) is None
    budget = OUTLIER_SLACK + 0.1 * MIN_POSES  # 2.8 rejections for 8 poses
    for n in range(1, int(budget) + 1):
        outlying = check.judge("A", sim.truth, seat, lifted, **judge)
        assert outlying.rejected == n and not outlying.check_off
        assert "is the probe seated?" in outlying.why
    outlying = check.judge("A", sim.truth, seat, lifted, **judge)
    assert outlying.check_off and outlying.rejected == int(budget) + 1
    assert check.judge("A", sim.truth, seat, lifted, **judge) is None  # off for this seat


def test_too_few_poses_are_not_judged(profile):
    sim = simulate_capture(profile, seats=["A"], n_per_seat=MIN_POSES, seed=4, noise=NO_NOISE)
    lifted = sim.data.readings_deg[-1] + np.array([0, 0.2, 0, 0, 0, 0])
    few = sim.data.readings_deg[: MIN_POSES - 1]
    assert SpreadCheck(["A"]).judge("A", sim.truth, few, lifted, calibrated=True) is None
