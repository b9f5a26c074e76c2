"""The stall watch, at injected times: when no pose has come for too long, and what was seen."""

from __future__ import annotations

import collections

from armcal.acquisition.stall import RATE_SAMPLES, STALL_S, StallWatch


def test_no_pose_for_stall_s_is_a_stall_with_what_was_seen_and_again_after_as_long():
    watch = StallWatch()
    watch.wait(100.0)
    watch.hinder("duplicate")
    watch.hinder("duplicate")
    watch.hinder("fault")
    assert watch.stalled(100.0 + STALL_S - 0.1) is None
    waited_s, seen = watch.stalled(100.0 + STALL_S)
    assert waited_s == STALL_S and seen == collections.Counter(duplicate=2, fault=1)
    assert watch.stalled(100.0 + 1.5 * STALL_S) is None  # said once, then after as long again
    waited_s, seen = watch.stalled(100.0 + 2 * STALL_S)
    assert waited_s == STALL_S and not seen


def test_a_pose_starts_the_wait_anew_and_the_operator_s_turn_is_no_stall():
    watch = StallWatch()
    watch.wait(0.0)
    watch.hinder("outlier")
    watch.progressed(50.0)
    assert watch.stalled(50.0 + STALL_S - 1) is None
    watch.pause()  # waiting for the operator's word
    watch.wait(500.0)
    watch.wait(510.0)  # already waiting: the wait began at 500
    assert watch.stalled(500.0 + STALL_S) is not None


def test_the_sample_rate_is_judged_once_enough_gaps_are_seen():
    watch = StallWatch()
    assert watch.median_gap_s() is None
    for _ in range(RATE_SAMPLES - 1):
        watch.gap(0.2)
    assert not watch.rate_known()
    watch.gap(0.01)
    assert watch.rate_known() and watch.median_gap_s() == 0.2
    assert not watch.rate_known()  # once
