"""What the TUI draws and writes as text, without Textual: Braille and block pictures, units,
incidents in words, the verdict."""

from __future__ import annotations

import numpy as np
from tui_helpers import unreadable

from armcal.acquisition.capture import CaptureState, Progress
from armcal.acquisition.capture_events import CapturedPose, CaptureEvent, EventKind, Stillness
from armcal.drivers.base import FaultEvent
from armcal.tui.faults import Incidents, counts_text, describe, incident_lines
from armcal.tui.plots import block_histogram, braille_scatter, nice_ceiling
from armcal.tui.result import two_figures
from armcal.tui.screens import event_line, this_run_pace
from armcal.tui.units import length, plural, um, wrap
from armcal.tui.widgets import SinglePointError, deciding


def test_braille_scatter_puts_each_point_in_its_dot():
    top_left, bottom_right, centre = (-1.0, 1.0), (0.999, -0.999), (0.0, 0.0)
    x, y = np.array([top_left, bottom_right, centre]).T
    blank = chr(0x2800)
    # dot 1 (left column, top row) of the first cell; dots 8 and 1 of the last one
    assert braille_scatter(x, y, width=2, height=2, half_range=1.0) == [
        chr(0x2801) + blank,
        blank + chr(0x2881),
    ]
    # a point beyond the range is clipped to the edge: right column, third row
    assert braille_scatter(np.array([5.0]), np.array([0.0]), 2, 1, 1.0) == [blank + chr(0x2820)]


def test_block_histogram_fills_the_height_with_its_fullest_bin():
    lines = block_histogram(np.array([0.1, 0.1, 0.1, 0.9]), bins=2, height=2, top=1.0)
    assert lines == ["█ ", "█▅"]  # 3 fill both rows (16 eighths); 1 fills 16/3, floored to 5


def test_figures_read_with_their_unit_and_no_negative_zero():
    assert [um(v) for v in (-0.001, 4.329, 16.84, 8775.2)] == ["0.00", "4.33", "16.8", "8775"]
    assert length(420_608.0) == "420.6 mm" and length(358.0) == "358 um"
    assert [nice_ceiling(v) for v in (0.7, 3.0, 8099.0)] == [1.0, 5.0, 10000.0]


def event(kind, joint, start_s, end_s=None, incident=1):
    return FaultEvent(start_s, kind, "msg", joint, joint, incident=incident, end_s=end_s)


def test_incidents_in_words_one_per_incident():
    incidents = Incidents()
    silent = event("silent", 4, 100.0)
    assert incidents.update([silent, silent]) == [silent]  # seen twice, one incident
    assert incidents.stalling(sample_s=99.9) == [silent]
    assert incidents.update([silent.ended(106.1)]) == []
    assert incidents.stalling(sample_s=106.2) == []
    late = event("host-timing", None, 107.0, 107.02, incident=2)
    crc = event("crc", None, 108.0, 108.01, incident=3)
    incidents.update([late, crc])
    assert incident_lines(list(incidents.by_number.values())) == [
        "J4 silent 6.1 s, recovered",
        "encoders CRC error once, recovered",
        "host timing: 1 pose dropped",
    ]
    assert describe(event("bus", None, 1.0)) == "bus error, ongoing"
    lost = FaultEvent(10.0, "lost", "bus lost: can0 gone (No such device); check ...")
    assert describe(lost) == "bus lost, ongoing"
    back = lost.ended(13.1)
    assert describe(back) == "bus back after 3.1 s"
    assert back.message == "bus back after 3.1 s (it was can0 gone (No such device); check ...)"
    assert counts_text({}) == "faults: none"
    assert counts_text({"silent": 1}) == "faults: 1 incident (silent 1)"


def test_a_reached_target_shows_the_digits_that_decide_it():
    assert deciding(7.97, 8.0) == "7.97"  # not "8.0", which reads as missing the target
    assert deciding(7.4, 8.0) == "7.4" and deciding(8.04, 8.0) == "8.04"
    assert deciding(7.9996, 8.0) == "7.9996"


def test_uncertainties_have_two_significant_figures():
    assert [two_figures(v) for v in (0.41, 0.0123, 12.34, 1340.0)] == [
        "0.41",
        "0.012",
        "12",
        "1340",
    ]


def test_plurals():
    assert [plural(n, "pose") for n in (0, 1, 2)] == ["0 poses", "1 pose", "2 poses"]


def test_host_timing_is_told_only_while_capturing():
    host = FaultEvent(1.0, "host-timing", "late", None, None, incident=1, end_s=1.01)
    assert incident_lines([host]) == ["host timing: 1 pose dropped"]
    assert incident_lines([host], capturing=False) == []


def test_the_pace_counts_this_run_only():
    still = Stillness(0.25, 25, (0.0,) * 6, None)
    earlier = [CapturedPose("A", 100.0 + k, (0.0,) * 6, still) for k in range(5)]  # last run
    now = [CapturedPose("A", 10_000.0 + 6 * k, (0.0,) * 6, still) for k in range(3)]
    progress = Progress(CaptureState.MOVING, "A", {"A": 8}, 20, 0, 0, None, None, None, None,
                        poses_per_min=1.0, time_left_s=720.0)  # fmt: skip
    paced = this_run_pace(progress, [*earlier, *now], since_s=9_000.0)
    assert paced.poses_per_min == 10.0  # 2 poses in 12 s, not the resumed journal's crawl
    assert paced.time_left_s == 72.0  # the 12 poses left at that pace
    assert this_run_pace(progress, earlier, since_s=9_000.0).poses_per_min is None


def test_lines_wrap_whole_figures_bars_and_bounds():
    verdict = (
        "PASS - held-out largest deviation 9.4 <= 60 um; predicted worst point (95 % bound) 50.6"
    )
    assert wrap(verdict + " <= 60 um", 78) == [
        "PASS - held-out largest deviation 9.4 <= 60 um; predicted worst point",
        "  (95 % bound) 50.6 <= 60 um",  # not "(95 %" / "bound)"
    ]
    assert wrap("the far end of the bar C-B = 300 mm, seat C", 30) == [
        "the far end of the bar",
        "  C-B = 300 mm, seat C",
    ]
    assert wrap("  seat V1: 2 sigma 7.1 um (tolerance 25.0 um) pass", 40) == [
        "  seat V1: 2 sigma 7.1 um (tolerance",
        "    25.0 um) pass",  # a card line's continuation indented under it
    ]


def test_the_screen_check_finds_what_the_technician_saw():
    # issue 23 at 80x24: a wrapped seat bar, a cut event, a split length and bound, "1 faults"
    seen = [
        " >C ██████████ 31/20   D ██████████",
        "31/20",
        "│ predicted worst point error 7.1… │",
        "move the probe to the far end of the bar C-B",
        "= 300 mm",
        "predicted worst point (95 %",
        "bound) 50.6 um; 1 faults, 1 fault messages",
    ]
    assert [w.split(":")[0] for w in unreadable(seen)] == [
        "bar without its count",
        "cut",
        "split",
        "split",
        "plural",
        "plural",
    ]
    assert unreadable([" >A ██░░ 5/20   B ░░░░ 0/20", "1 pose, 2 faults, 1 fault message"]) == []


def test_a_tip_far_from_its_seat_is_not_said_to_be_in_it():
    error = SinglePointError()
    error.seat, error.basis, error.radius_mm = "B", "live fit", 25.0
    error.live_error_mm, error.seat_f_mm, error.duplicates = 0.0031, 0.00549, 1
    figures = "seat F 5.49 um (live fit); 1 duplicate"
    assert error.text() == f"seat B: tip 3.10 um off its mean, {figures}"
    error.live_error_mm = 261.3  # the guide sent the probe to D: never "seat B: tip 261.3 mm"
    assert error.text() == f"tip not in seat B (261.3 mm away), {figures}"


def test_a_forecast_is_short_in_the_latest_events():
    said = "predicted worst point error 7.1 um, worst length error 11.9 um (upper bounds, 95 %)"
    figures = {"worst_point_um": 7.14, "worst_length_um": 11.93, "poses": 186, "update_ms": 65}
    forecast = CaptureEvent(EventKind.PREDICTION, said, 0.0, "A", figures=figures)
    assert event_line(forecast) == "pred 7.1 / 11.9 um, 186 poses"  # 30 columns: one line
    no_bar = CaptureEvent(
        EventKind.PREDICTION, said, 0.0, "A", figures=figures | {"worst_length_um": None}
    )
    assert event_line(no_bar) == "pred 7.1 um, 186 poses"
    captured = CaptureEvent(EventKind.CAPTURED, "captured 3/20 in seat A", 0.0, "A")
    assert event_line(captured) == "captured 3/20 in seat A"
