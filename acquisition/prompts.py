"""The capture's words to the operator: what to do next, and why a pose was not taken.

Kept apart from the state machine so the wording is read (and changed) in one place; the TUI's
banner and the journal show these texts as they are.
"""

from __future__ import annotations

import collections
from typing import TYPE_CHECKING

from armcal.acquisition.seatbook import OffSeat

if TYPE_CHECKING:  # the settings are the capture's; the words only quote them
    from armcal.acquisition.capture import CaptureSettings

#: What an operator does to give poses in a seat.
SHAKE = "move the joints through their range, holding still now and then"
HOLD_STILL = "hold still"
ALL_SEATS_DONE = "all seats have their poses"
#: Hindrances by the name a stall gives them (the others go by their kind).
_HINDRANCE_NAMES = {"off_seat": "off-seat pose", "seat_full": "full-seat pose"}


def seat_prompt(seat: str, captured: int, poses_per_seat: int, *, confirm: bool) -> str:
    """Seat the probe (and confirm it, or give poses), saying how far the seat is."""
    have = f" ({captured}/{poses_per_seat} captured)" if captured else ""
    if confirm:
        return f"seat the probe in {seat}{have}, then confirm"
    return f"seat the probe in {seat}{have} and {SHAKE}"


def next_step(pending: list[str]) -> str:
    """The first seat still taking poses, or that none is."""
    return f"seat the probe in {pending[0]}" if pending else ALL_SEATS_DONE


def seat_selected(seat: str) -> str:
    return f"seat {seat}: {SHAKE}"


def seat_recognised(seat: str) -> str:
    return f"probe recognised in seat {seat}"


def off_seat(current: str, off: OffSeat) -> str:
    if off.near is not None:
        why = f"the tip is in seat {off.near}, not {current}"
    else:
        why = f"the tip is {off.distance_mm:.1f} mm from seat {current}'s mean"
    return f"off seat: {why}; pose ignored"


def seat_full(seat: str, pending: list[str]) -> str:
    return f"the probe is in seat {seat}, which is full: {next_step(pending)}"


def duplicate(index: int, distance_deg: float, min_separation_deg: float) -> str:
    """A pose refused for repeating pose ``index`` (0-based) of the seat's poses."""
    return (
        f"duplicate rejected: {distance_deg:.1f} deg from pose {index + 1} "
        f"(need > {min_separation_deg:g} deg); move the joints further"
    )


def outlier(why: str) -> str:
    return f"rejected: {why}"


def reseat(seat: str) -> str:
    return f"re-seat the probe in {seat}, then move to the next pose"


def spread_check_off(seat: str, rejected: int, why: str) -> str:
    """The seat rejected more poses than a seated probe would give: the check, not the poses,
    is likely wrong (the nominal arm far off in these configurations)."""
    return (
        f"{rejected} poses in seat {seat} lay outside its spread "
        f"(the latest: {why}); that many means the nominal arm is off in these "
        f"configurations rather than the probe: the spread check is off for seat {seat} "
        "and the fit screens its poses. If the probe is loose in the cone, re-seat it and "
        "undo the poses taken since"
    )


def captured(
    seat: str, in_seat: int, in_all: int, settings: CaptureSettings, seat_f_mm: float | None
) -> str:
    """A pose taken: the seat's count (and the ceiling's, with ``max_poses``), and its F."""
    total = settings.poses_per_seat
    text = f"captured {in_seat}/{total} in seat {seat}"
    if settings.max_poses is not None:
        least = in_seat if in_seat > total else f"{in_seat}/{total}"
        text = f"captured {least} in seat {seat} ({in_all} of at most "
        text += f"{settings.max_poses} in all)"
    if seat_f_mm is not None:
        text += f"; seat F {seat_f_mm:.3f} mm"
    return text


def capturing_on(poses_per_seat: int) -> str:
    return f"every seat has its {poses_per_seat} poses; capturing on towards the target"


def all_captured(settings: CaptureSettings) -> str:
    if settings.max_poses is not None:
        return f"{settings.max_poses} poses captured: the most allowed (max_poses)"
    return ALL_SEATS_DONE


def undone(seat: str, captured: int, poses_per_seat: int) -> str:
    return f"pose undone: seat {seat} back to {captured}/{poses_per_seat}"


def fault(message: str) -> str:
    return f"fault: {message}"


def no_still_window(settings: CaptureSettings, median_gap_s: float | None) -> str:
    """Why no window was still long enough: the sample rate against the settings, or the arm."""
    if median_gap_s is not None and median_gap_s > settings.max_gap_s:
        return (
            f"samples come every {median_gap_s:.3g} s, more than --max-gap-s "
            f"{settings.max_gap_s:g}: no window can be still; raise --max-gap-s"
        )
    return (
        f"hold the arm still for {settings.hold_s:g} s (--hold-s), every joint within "
        f"{settings.still_tol_deg:g} deg (--still-tol-deg)"
    )


def stalled(
    settings: CaptureSettings,
    seat: str,
    waited_s: float,
    seen: collections.Counter[str],
    *,
    moving_away: bool,
    pending: list[str],
    median_gap_s: float | None,
) -> str:
    """No pose for a while in ``seat``: what stood in the way (``seen``, or the arm not moved
    away from the latest pose, or no still window) and what to do."""
    if seen:
        what = ", ".join(
            f"{n} {_HINDRANCE_NAMES.get(kind, kind)}{'' if n == 1 else 's'}"
            for kind, n in seen.most_common()
        )
        todo = _advice(seen.most_common(1)[0][0], settings, seat, pending)
    elif moving_away:
        what = f"the arm stayed within {settings.min_separation_deg:g} deg of the latest pose"
        todo = "move on to the next pose"
    else:
        what, todo = "no still window", no_still_window(settings, median_gap_s)
    return f"no pose captured for {waited_s:.0f} s in seat {seat} ({what}): {todo}"


def _advice(hindrance: str, settings: CaptureSettings, seat: str, pending: list[str]) -> str:
    """What to do about the hindrance seen most."""
    if hindrance == "duplicate":
        return (
            "move the joints further between poses (--min-separation-deg "
            f"{settings.min_separation_deg:g})"
        )
    if hindrance == "off_seat":
        return (
            f"seat the probe in {seat} (a tip farther than --seat-radius-mm "
            f"{settings.seat_radius_mm:g} from a seat's mean is off seat)"
        )
    if hindrance == "seat_full":
        return next_step(pending)
    if hindrance == "outlier":
        return f"re-seat the probe in {seat}"
    return "see the faults above: the encoders are not giving clean samples"
