"""What the banner says: the step and the next action for each state (no Textual).

Each function returns ``(action, kind)``; ``kind`` is the banner's CSS class (``step``,
``paused``, ``done``, ``fail``, ``running``).
"""

from __future__ import annotations

from collections.abc import Sequence

from armcal.acquisition.capture import CaptureSettings, CaptureState, Progress
from armcal.drivers.base import FaultEvent


def not_answering(fault: FaultEvent) -> str:
    return f"joint {fault.joint} not answering" if fault.joint else "the encoders are not answering"


def capture_banner(
    progress: Progress,
    capture: CaptureSettings,
    pause: FaultEvent | None,
    asked_seat: str | None = None,
) -> tuple[str, str]:
    """The capture's banner; ``pause`` is the fault that stopped the samples, if any;
    ``asked_seat`` the seat the latest seat prompt sent the probe to. It never names a seat
    with the tip far from it: a tip beyond ``seat_radius_mm`` of the seat's mean, or a prompt
    for another seat, is "move the probe to seat C"."""
    seats = capture.seats
    if pause is not None:
        if progress.sample_s is None:
            return "PAUSED - no answer from the encoders yet; check cable and power", "paused"
        return f"PAUSED - {not_answering(pause)}; hold still", "paused"
    if progress.state is CaptureState.DONE:
        return "DONE - every seat has its poses; press i to calibrate", "done"
    step = f"Step {seats.index(progress.seat) + 1} of {len(seats)}"
    seat = f"seat {progress.seat}"
    probe = progress.probe_seat
    if progress.state is not CaptureState.WAIT_SEAT and probe not in (None, progress.seat):
        # the seat changed on its own (a full seat): never "seat B: ..." while the probe is in A
        return f"{step} - move the probe from seat {probe} to {seat}", "step"
    if progress.state is not CaptureState.WAIT_SEAT and asked_seat not in (None, progress.seat):
        return f"{step} - move the probe to seat {asked_seat}", "step"
    off = progress.live_error_mm is not None and progress.live_error_mm > capture.seat_radius_mm
    if progress.state in (CaptureState.MOVING, CaptureState.HOLDING) and off:
        return f"{step} - the tip is not in {seat}: move the probe to {seat}", "step"
    actions = {
        CaptureState.WAIT_SEAT: f"put the probe in {seat}, then press Enter",
        CaptureState.MOVING: f"{seat}: swing every joint, hold still now and then",
        CaptureState.HOLDING: f"{seat}: hold still",
        CaptureState.MOVE_AWAY: f"{seat}: move on to a new pose",
    }
    return f"{step} - {actions[progress.state]}", "step"


def live_banner(status: Sequence[str], fault: FaultEvent | None) -> tuple[str, str]:
    """The live view's banner; ``fault`` is the failed read's, None while samples arrive."""
    if fault is not None:
        stale = "its angle is stale" if fault.joint else "the angles are stale"
        return f"FAULT - {not_answering(fault)}; {stale}", "paused"
    faulted = [j for j, s in enumerate(status, start=1) if s not in ("OK", "-")]
    if faulted:
        return f"CHECK - joint {faulted[0]} reports {status[faulted[0] - 1]}", "paused"
    if all(s == "-" for s in status):
        return "Connecting to the encoders...", "step"
    return "Live - move each joint and watch its angle; press c to capture poses", "step"
