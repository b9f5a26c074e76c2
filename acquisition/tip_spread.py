"""Live rejection of a still pose whose tip lies far outside its seat's spread.

A probe lifted out of its cone, or an encoder glitch, gives a still pose that is distinct and in
the right seat, and yet spoils the fit. The tips are computed with the machine's display
parameters (the nominal ones unless a calibration is given), whose error is systematic: it
depends on the arm's configuration, by millimetres between an elbow-up and an elbow-down
reach of one seat. So a new pose is judged only against the seat's poses in a *comparable*
configuration (joints 1 to 3 each within :data:`COMPARABLE_DEG` of its own), and only once there
are :data:`MIN_POSES` of them: its tip's distance from their mean tip is compared with their
distances from that mean, and it is rejected when it exceeds ``max(median + SPREAD_K * MAD,
FLOOR_MM)`` (MAD scaled by 1.4826 to a standard deviation). With a calibration's parameters (error:
noise) every pose of the seat is comparable. A pose in a configuration not seen before is not
judged here; the identification's outlier screening judges every pose.

A check that rejects good poses over and over would stall the capture: :class:`SpreadCheck` turns
a seat's check off (and the operator is told why) once it has rejected more than
``OUTLIER_SLACK + OUTLIER_SHARE * poses captured in the seat``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from armcal.calib.kinematics import tip_points
from armcal.drivers.base import wrap_deg

#: Comparable poses a new pose needs before their spread is trusted.
MIN_POSES = 8
#: How many scaled MADs beyond the median a tip may lie. Nominal tips spread by the arm's
#: systematic error, which grows as new joint configurations come: in 8000 simulated captures
#: (two profiles, 8 to 60 poses) a correct pose lay at most 12.4 MADs out.
SPREAD_K = 15.0
#: Never reject a tip this close to the comparable poses' mean (mm).
FLOOR_MM = 0.05
#: Joints 1 to 3 of a comparable pose each lie within this of the new pose's (deg).
COMPARABLE_DEG = 45.0
#: The rejections a seat's check may make before it is turned off: this many, and this share
#: of the poses captured in the seat.
OUTLIER_SLACK = 2
OUTLIER_SHARE = 0.1


def off_spread(
    params: np.ndarray,
    seat_readings_deg: np.ndarray,
    reading_deg: np.ndarray,
    *,
    calibrated: bool = False,
) -> str | None:
    """Why the still pose ``reading_deg`` (6,) is refused from a seat whose poses have
    ``seat_readings_deg`` (n, 6), or None when it lies within the spread of the seat's poses
    in a comparable configuration (or there are too few of those to tell). With
    ``calibrated`` parameters (a calibration's: their error is noise, whatever the
    configuration) every pose of the seat is comparable."""
    reading = np.asarray(reading_deg, dtype=float)
    comparable = np.asarray(seat_readings_deg, dtype=float).reshape(-1, 6)
    if not calibrated:
        near = np.abs(wrap_deg(comparable[:, :3] - reading[:3])).max(axis=1) <= COMPARABLE_DEG
        comparable = comparable[near]
    if len(comparable) < MIN_POSES:
        return None
    tips = tip_points(params, np.vstack([comparable, reading]))[0]
    distances = np.linalg.norm(tips - tips[:-1].mean(axis=0), axis=1)
    others, mine = distances[:-1], float(distances[-1])
    median = float(np.median(others))
    mad = 1.4826 * float(np.median(np.abs(others - median)))
    limit = max(median + SPREAD_K * mad, FLOOR_MM)
    if mine <= limit:
        return None
    digits = 2
    while round(mine, digits) <= round(limit, digits) and digits < 6:
        digits += 1  # the figures printed must show the pose beyond the limit
    return (
        f"tip {mine:.{digits}f} mm from the mean of the seat's {len(comparable)} poses in a "
        f"similar configuration, beyond the {limit:.{digits}f} mm they allow: is the probe seated?"
    )


@dataclass(frozen=True)
class Outlying:
    """A still pose outside its seat's spread: ``why``, and the seat's ``rejected`` count with
    it. With ``check_off`` that count is more than the seat's check may make: the check is
    turned off and the pose taken."""

    why: str
    rejected: int
    check_off: bool


class SpreadCheck:
    """Each seat's live spread check, and the seats whose check was turned off this run."""

    def __init__(self, seats: Sequence[str]) -> None:
        self._rejected: dict[str, int] = dict.fromkeys(seats, 0)
        self._off: set[str] = set()

    def judge(
        self,
        seat: str,
        params: np.ndarray,
        seat_readings_deg: np.ndarray,
        reading_deg: np.ndarray,
        *,
        calibrated: bool,
    ) -> Outlying | None:
        """None when the pose may be taken (within the spread, or the seat's check is off);
        else why not, counted as a rejection unless it turns the check off."""
        if seat in self._off:
            return None
        why = off_spread(params, seat_readings_deg, reading_deg, calibrated=calibrated)
        if why is None:
            return None
        rejected = self._rejected[seat] + 1
        if rejected > OUTLIER_SLACK + OUTLIER_SHARE * len(seat_readings_deg):
            self._off.add(seat)
            return Outlying(why, rejected, check_off=True)
        self._rejected[seat] = rejected
        return Outlying(why, rejected, check_off=False)
