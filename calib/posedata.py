"""A measured pose set: sensor readings and the seat each pose was taken in."""

from __future__ import annotations

import hashlib
from functools import cached_property

import numpy as np

from armcal.calib.kinematics import PoseSet

DEFAULT_SEAT = "A"
#: An absolute encoder reports at most one turn either side of zero (degrees): a reading beyond
#: is a unit mix-up or a corrupted value, refused where pose files and journals are read.
READING_LIMIT_DEG = 360.0


class PoseData:
    """N poses: ``readings_deg`` (N, 6) sensor readings in degrees, ``seats`` (N,) seat labels.

    All poses are in seat :data:`DEFAULT_SEAT` when ``seats`` is None. Treat as immutable.
    """

    def __init__(self, readings_deg: np.ndarray, seats: np.ndarray | None = None) -> None:
        readings = np.asarray(readings_deg, dtype=float)
        if readings.ndim != 2 or readings.shape[1] != 6:
            raise ValueError(f"sensor readings must have shape (N, 6), got {readings.shape}")
        labels = np.full(len(readings), DEFAULT_SEAT) if seats is None else np.asarray(seats, str)
        if labels.shape != (len(readings),):
            raise ValueError("one seat label is needed per pose")
        self.readings_deg = readings
        self.seats = labels

    def __len__(self) -> int:
        return self.readings_deg.shape[0]

    @cached_property
    def seat_names(self) -> tuple[str, ...]:
        """Seat labels in order of first appearance."""
        _, first = np.unique(self.seats, return_index=True)
        return tuple(str(self.seats[i]) for i in sorted(first))

    @cached_property
    def seat_index(self) -> np.ndarray:
        """(N,) index of each pose's seat in :attr:`seat_names`."""
        lookup = {name: i for i, name in enumerate(self.seat_names)}
        return np.array([lookup[c] for c in self.seats], dtype=np.int64)

    @cached_property
    def pose_set(self) -> PoseSet:
        return PoseSet(self.readings_deg)

    @cached_property
    def grouped(self) -> tuple[PoseSet, np.ndarray]:
        """The poses sorted by seat, and the (n_cones + 1,) offsets of each seat's run in it.

        Contiguous seats let the fused objective kernel sum each seat without scatter.
        """
        order = np.argsort(self.seat_index, kind="stable")
        counts = np.bincount(self.seat_index, minlength=len(self.seat_names))
        return PoseSet(self.readings_deg[order]), np.concatenate([[0], np.cumsum(counts)])

    def digest(self) -> str:
        """SHA-256 of the readings and seat labels: names the data a parameter file came from."""
        h = hashlib.sha256(np.ascontiguousarray(self.readings_deg, dtype="<f8").tobytes())
        h.update("\n".join(self.seats.tolist()).encode())
        return h.hexdigest()

    def subset(self, indices: np.ndarray) -> PoseData:
        """The poses at ``indices`` (an index or boolean array)."""
        return PoseData(self.readings_deg[indices], self.seats[indices])
