"""The seats' book: poses filed by seat, duplicates, the seat of a tip, and each seat's F."""

from __future__ import annotations

import numpy as np
import pytest

from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.capture_events import CapturedPose, Stillness
from armcal.acquisition.seatbook import OffSeat, SeatBook
from armcal.base.errors import ConfigError
from armcal.calib.metrics import seat_statistics
from armcal.calib.posedata import PoseData
from armcal.sim_fixtures.arm import NO_NOISE, simulate_capture

STILL = Stillness(0.25, 26, (0.001,) * 6, None)


@pytest.fixture(scope="module")
def arm(profile):
    """Noise-free readings of a slightly wrong (true) arm in seats A, B and C, 6 each."""
    return simulate_capture(profile, seats=["A", "B", "C"], n_per_seat=6, seed=5, noise=NO_NOISE)


def readings(arm, seat):
    return arm.data.readings_deg[arm.data.seats == seat]


def pose(seat, reading, t_s=0.0):
    return CapturedPose(seat, t_s, tuple(float(v) for v in reading), STILL)


def book_of(profile, seats=("A", "B", "C"), **kw):
    settings = CaptureSettings(**({"seats": seats, "poses_per_seat": 6} | kw))
    return SeatBook(settings, profile.nominal)


def test_a_pose_closer_than_min_separation_to_one_of_its_seat_is_its_duplicate(profile, arm):
    a = readings(arm, "A")
    near = a[1] + np.array([3.0, 0, 0, 0, 0, 4.0])  # 5 deg away in joint space
    wrapped = a[2].copy()
    wrapped[3] += 359.0  # 1 deg the short way round
    for separation_deg, found in ((5.0, (1, pytest.approx(5.0))), (4.9, None)):
        book = book_of(profile, min_separation_deg=separation_deg)
        for r in a[:3]:
            book.add(pose("A", r), profile.nominal)
        assert book.duplicate_of("A", near) == found  # within the separation, not beyond
        assert book.duplicate_of("B", a[1]) is None  # another seat's poses never count
        index, distance = book.duplicate_of("A", wrapped)
        assert index == 2 and distance == pytest.approx(1.0)


def test_the_index_of_a_duplicate_points_into_every_pose_captured(profile, arm):
    book = book_of(profile)
    book.add(pose("A", readings(arm, "A")[0]), profile.nominal)
    book.add(pose("B", readings(arm, "B")[0]), profile.nominal)
    book.add(pose("B", readings(arm, "B")[1]), profile.nominal)
    index, _ = book.duplicate_of("B", readings(arm, "B")[1])
    assert book.poses[index].seat == "B" and index == 2


def test_a_pose_is_in_the_seat_whose_mean_tip_it_lies_near(profile, arm):
    manual, auto = book_of(profile), book_of(profile, auto_seat=True)
    for book in (manual, auto):
        for seat in ("A", "B"):
            for r in readings(arm, seat)[:3]:
                book.add(pose(seat, r), profile.nominal)
    in_a, in_b, in_c = (readings(arm, s)[4] for s in ("A", "B", "C"))
    assert manual.seat_of(in_a, "A") == "A"
    assert auto.seat_of(in_b, "A") == "B"
    off = manual.seat_of(in_b, "A")
    assert isinstance(off, OffSeat) and off.near == "B"
    # far from every seat with poses: the next seat not yet started, with auto_seat
    assert auto.seat_of(in_c, "A") == "C"
    off = manual.seat_of(in_c, "A")
    assert off.near is None and off.distance_mm > 100.0
    # a seat with no poses yet takes a pose near no other seat, and refuses one near another
    assert manual.seat_of(in_c, "C") == "C"
    assert manual.seat_of(in_a, "C").near == "A"


def test_a_seat_s_f_is_its_own_poses_with_the_parameters_given(profile, arm):
    book = book_of(profile)
    a = readings(arm, "A")
    book.add(pose("A", a[0]), arm.truth)
    assert book.seat_f_mm("A") is None  # one pose: no spread yet
    for r in a[1:4]:
        book.add(pose("A", r), arm.truth)
    for r in readings(arm, "B")[:4]:
        book.add(pose("B", r), arm.truth)
    alone = PoseData(a[:4], np.array(["A"] * 4))
    assert book.seat_f_mm("A") == pytest.approx(seat_statistics(arm.truth, alone)[0].objective_mm)
    # the true arm's noise-free poses of one seat meet in one point; the nominal arm's do not
    assert book.seat_f_mm("A") < 1e-6
    book.add(pose("A", a[4]), profile.nominal)
    assert book.seat_f_mm("A") > 0.01
    assert book.pop(arm.truth).readings_deg == pose("A", a[4]).readings_deg
    assert book.seat_f_mm("A") < 1e-6 and book.counts() == {"A": 4, "B": 4, "C": 0}


def test_live_error_is_the_tip_s_distance_from_its_seat_s_mean(profile, arm):
    book = book_of(profile)
    a = readings(arm, "A")
    assert book.live_error_mm("A", a[0], arm.truth) is None
    for r in a[:3]:
        book.add(pose("A", r), arm.truth)
    assert book.live_error_mm("A", a[5], arm.truth) < 1e-6
    assert book.live_error_mm("A", readings(arm, "B")[0], arm.truth) > 100.0


def test_a_seat_is_full_at_poses_per_seat_and_with_a_ceiling_any_seat_takes_more(profile, arm):
    book = book_of(profile, seats=("A", "B"), poses_per_seat=2)
    for r in readings(arm, "A")[:2]:
        book.add(pose("A", r), profile.nominal)
    assert book.full("A") and not book.full("B") and book.pending() == ["B"]
    ceiling = book_of(profile, seats=("A", "B"), poses_per_seat=2, max_poses=5)
    for seat in ("A", "B"):
        for r in readings(arm, seat)[:2]:
            ceiling.add(pose(seat, r), profile.nominal)
    assert ceiling.beyond_least() and not ceiling.full("A") and ceiling.least_poses() == 4
    ceiling.add(pose("A", readings(arm, "A")[2]), profile.nominal)
    assert ceiling.all_full() and ceiling.pending() == []


def test_a_pose_in_a_seat_not_in_the_book_is_refused_by_name(profile, arm):
    with pytest.raises(ConfigError, match="a pose in seat 'Z'"):
        book_of(profile).add(pose("Z", readings(arm, "A")[0]), profile.nominal)


def test_the_pace_is_over_the_seat_s_latest_poses_and_says_the_time_its_rest_takes(profile, arm):
    book = book_of(profile, seats=("A", "B"), poses_per_seat=6)
    book.add(pose("A", readings(arm, "A")[0], t_s=0.0), profile.nominal)
    assert book.pace("A", 10) == (None, None)  # one pose: no pace yet
    book.add(pose("B", readings(arm, "B")[0], t_s=5.0), profile.nominal)
    for i, r in enumerate(readings(arm, "A")[1:4], 1):
        book.add(pose("A", r, t_s=60.0 + 10.0 * i), profile.nominal)  # 70, 80, 90 s
    assert book.pace("A", 3) == (pytest.approx(6.0), pytest.approx(20.0))  # 2 left at 10 s
    assert book.pace("A", 10) == (pytest.approx(2.0), pytest.approx(60.0))  # over all four
