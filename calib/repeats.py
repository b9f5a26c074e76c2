"""Repeated poses: exact copies (refused where poses are read) and near-copies (counted).

A copy is not a new measurement: the prediction took copies for independent evidence, and a
pose file repeated 10 times turned FAIL into PASS. Exact copies are refused by the pose file
and journal readers; poses closer than a capture would keep (its ``min_separation_deg``) are
counted and named in the identification's notes (how the prediction weighs them is the
prediction's own business).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from armcal.calib.posedata import PoseData


def exact_copies(
    readings: Sequence[Sequence[float]], seats: Sequence[str] | None
) -> list[tuple[int, int]]:
    """``(copy, first)`` indices of every pose that repeats an earlier one exactly (the same
    readings in the same seat)."""
    first: dict[tuple, int] = {}
    copies = []
    for i, pose in enumerate(readings):
        key = (tuple(pose), None if seats is None else seats[i])
        if key in first:
            copies.append((i, first[key]))
        else:
            first[key] = i
    return copies


def copies_message(copies: Sequence[tuple[int, int]], names: Sequence[str]) -> str:
    """What :func:`exact_copies` found, naming the first few (``names``: each pose's name)."""
    shown = ", ".join(f"{names[i]} repeats {names[j]}" for i, j in copies[:5])
    more = f" and {len(copies) - 5} more" if len(copies) > 5 else ""
    return (
        f"{len(copies)} pose(s) given twice exactly ({shown}{more}): a copy is not a new "
        "measurement and would make the prediction look better; remove the copies"
    )


def near_copies(data: PoseData, min_separation_deg: float) -> int:
    """How many poses have another of their seat within ``min_separation_deg`` (the joint-space
    distance of wrapped differences, as the capture measures it)."""
    from scipy.spatial import cKDTree  # imported here: reading a pose file loads no scipy

    close: set[int] = set()
    for seat in data.seat_names:
        indices = np.flatnonzero(data.seats == seat)
        tree = cKDTree(np.mod(data.readings_deg[indices], 360.0), boxsize=360.0)
        for i, j in tree.query_pairs(min_separation_deg):
            close.update((int(indices[i]), int(indices[j])))
    return len(close)
