"""Live rejection of a still pose whose tip lies far outside its seat's spread.

A probe lifted out of its cone, or an encoder glitch, gives a still pose that is distinct and in
the right seat, and yet spoils the fit. Once a seat has :data:`MIN_POSES` poses, the distance of
a new pose's tip from the seat's mean tip (computed with the machine's display parameters: the
nominal ones unless a calibration is given) is compared with the distances of the seat's poses
from that mean: it is rejected when it exceeds ``max(median + SPREAD_K * MAD, FLOOR_MM)`` (MAD
scaled by 1.4826 to a standard deviation). With nominal parameters the spread is the arm's
systematic error (mm), so only gross slips are caught; with a calibration, the noise (um).
"""

from __future__ import annotations

import numpy as np

from armcal.calib.kinematics import tip_points

#: Poses a seat needs before its spread is trusted.
MIN_POSES = 8
#: How many scaled MADs beyond the median a tip may lie. Nominal tips spread by the arm's
#: systematic error, which grows as new joint configurations come: in 8000 simulated captures
#: (two profiles, 8 to 60 poses) a correct pose lay at most 12.4 MADs out.
SPREAD_K = 15.0
#: Never reject a tip this close to the seat's mean (mm).
FLOOR_MM = 0.05


def off_spread(
    params: np.ndarray, seat_readings_deg: np.ndarray, reading_deg: np.ndarray
) -> str | None:
    """Why the still pose ``reading_deg`` (6,) is refused from a seat whose poses have
    ``seat_readings_deg`` (n, 6), or None when it lies within the seat's spread."""
    if len(seat_readings_deg) < MIN_POSES:
        return None
    tips = tip_points(params, np.vstack([seat_readings_deg, reading_deg]))[0]
    distances = np.linalg.norm(tips - tips[:-1].mean(axis=0), axis=1)
    others, mine = distances[:-1], float(distances[-1])
    median = float(np.median(others))
    mad = 1.4826 * float(np.median(np.abs(others - median)))
    if mine <= max(median + SPREAD_K * mad, FLOOR_MM):
        return None
    return (
        f"tip {mine:.2f} mm from the seat's mean where the others lie within "
        f"{others.max():.2f} mm: is the probe seated?"
    )
