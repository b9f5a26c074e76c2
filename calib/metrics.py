"""Single-point repeatability statistics a user compares with the paper and the standards.

Per seat, from the deviations ``p_k - mean(p)`` of the computed tips:

- E = |p_k - mean(p)|: max, min, mean, std (the paper's Table 5), and ``F = mean + 3 std``;
- the x, y, z components as absolute deviations |dx|, |dy|, |dz|: max, min, mean, std (the
  paper's Tables 6 to 8, whose "before" rows are clearly absolute values);
- ASME B89.4.22 single-point articulation test: the largest deviation from the mean point
  (``spat_max_mm`` = max E) and ``2 sigma = 2 sqrt(sum E^2 / (N - 1))``;
- FARO-style field SPAT: ``(max - min) / 2`` of x, y and z separately.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from armcal.calib.objective import deviations
from armcal.calib.posedata import PoseData


@dataclass(frozen=True)
class Spread:
    """max, min, mean and sample std of a set of non-negative distances, in mm."""

    max: float
    min: float
    mean: float
    std: float

    @classmethod
    def of(cls, values: np.ndarray) -> Spread:
        std = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
        return cls(float(values.max()), float(values.min()), float(values.mean()), std)


@dataclass(frozen=True)
class SeatStatistics:
    """Repeatability of one seat (all lengths in mm)."""

    seat: str
    poses: int
    objective_mm: float
    error: Spread
    x: Spread
    y: Spread
    z: Spread
    spat_max_mm: float
    spat_2sigma_mm: float
    half_range_mm: tuple[float, float, float]

    def to_dict(self) -> dict:
        return asdict(self)


def seat_statistics(params: np.ndarray, data: PoseData) -> list[SeatStatistics]:
    """Statistics of each seat in ``data.seat_names`` order for one parameter vector (27,)."""
    dev = deviations(params, data)[0]
    out = []
    for i, seat in enumerate(data.seat_names):
        d = dev[data.seat_index == i]
        e = np.linalg.norm(d, axis=1)
        n = len(e)
        error = Spread.of(e)
        half_range = (d.max(axis=0) - d.min(axis=0)) / 2.0
        out.append(
            SeatStatistics(
                seat=seat,
                poses=n,
                objective_mm=error.mean + 3.0 * error.std,
                error=error,
                x=Spread.of(np.abs(d[:, 0])),
                y=Spread.of(np.abs(d[:, 1])),
                z=Spread.of(np.abs(d[:, 2])),
                spat_max_mm=error.max,
                spat_2sigma_mm=float(2.0 * np.sqrt(np.sum(e * e) / max(n - 1, 1))),
                half_range_mm=(float(half_range[0]), float(half_range[1]), float(half_range[2])),
            )
        )
    return out
