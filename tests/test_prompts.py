"""The operator's words: what a stall says, and the counts a capture reports."""

from __future__ import annotations

import collections

from armcal.acquisition import prompts
from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.seatbook import OffSeat

SETTINGS = CaptureSettings(seats=("A", "B"), poses_per_seat=20)


def stalled(seen, *, moving_away=False, pending=("B",), gap_s=0.01):
    return prompts.stalled(
        SETTINGS,
        "A",
        61.2,
        collections.Counter(seen),
        moving_away=moving_away,
        pending=list(pending),
        median_gap_s=gap_s,
    )


def test_a_stall_names_what_stood_in_the_way_and_advises_on_the_most_seen():
    text = stalled({"duplicate": 3, "off_seat": 1})
    assert text == (
        "no pose captured for 61 s in seat A (3 duplicates, 1 off-seat pose): move the joints "
        "further between poses (--min-separation-deg 5)"
    )
    assert stalled({"seat_full": 2}).endswith("(2 full-seat poses): seat the probe in B")
    assert stalled({"fault": 1}).endswith("the encoders are not giving clean samples")


def test_a_stall_with_nothing_seen_is_the_arm_not_moved_away_or_no_still_window():
    assert stalled({}, moving_away=True).endswith(
        "(the arm stayed within 5 deg of the latest pose): move on to the next pose"
    )
    assert "(no still window): hold the arm still for 0.25 s (--hold-s)" in stalled({})
    assert stalled({}, gap_s=0.3).endswith(
        "samples come every 0.3 s, more than --max-gap-s 0.1: no window can be still; "
        "raise --max-gap-s"
    )


def test_a_capture_says_its_seat_s_count_and_with_a_ceiling_the_poses_in_all():
    assert prompts.captured("A", 3, 3, SETTINGS, None) == "captured 3/20 in seat A"
    assert prompts.captured("A", 3, 23, SETTINGS, 0.0125) == (
        "captured 3/20 in seat A; seat F 0.013 mm"
    )
    ceiling = CaptureSettings(seats=("A", "B"), poses_per_seat=20, max_poses=60)
    assert prompts.captured("A", 25, 45, ceiling, None) == (
        "captured 25 in seat A (45 of at most 60 in all)"
    )


def test_an_off_seat_pose_says_where_its_tip_is():
    assert prompts.off_seat("A", OffSeat("B", 300.0)) == (
        "off seat: the tip is in seat B, not A; pose ignored"
    )
    assert prompts.off_seat("A", OffSeat(None, 31.26)) == (
        "off seat: the tip is 31.3 mm from seat A's mean; pose ignored"
    )
