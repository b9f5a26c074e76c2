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
"""

from __future__ import annotations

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
