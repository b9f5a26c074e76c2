"""What was recorded: the calibrations and verifications in the records database, and two of
them compared. Apart from :mod:`armcal.api.jobs`, so ``armcal history`` loads no identification
(no scipy: ``bench/startup.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from armcal.calib.objective import objective
from armcal.calib.posedata import PoseData
from armcal.change import Comparison, check_comparable
from armcal.change import compare as compare_records
from armcal.records import Record, Records


def history(arm: str | None = None, db: str | Path | None = None) -> list[Record]:
    """The recorded calibrations and verifications, oldest first (of ``arm`` only, if given);
    ``db`` None: ``$ARMCAL_DB``, else the user's data directory."""
    with Records(db, create=False) as records:  # nothing recorded yet: none, nothing made
        return records.list(arm)


@dataclass(frozen=True)
class Compared:
    """Two records compared: every parameter's change against its limit, whether the arm
    changed (:class:`armcal.change.Comparison`), and F of each record's parameters on its own
    and on the other's poses (mm; None where a record keeps no poses)."""

    comparison: Comparison
    f_mm: dict[str, float | None]

    def to_dict(self) -> dict[str, Any]:
        c = self.comparison
        return {
            "a": c.old.id,
            "b": c.new.id,
            "changes": c.changes,
            "limits": c.limits,
            "f_mm": self.f_mm,
            **c.to_dict(),
        }


def compare(a: int, b: int, db: str | Path | None = None) -> Compared:
    """Record ``a`` against record ``b`` (ids of :func:`history`).

    :raises ConfigError: no such record, or two of another kind or arm.
    """
    with Records(db, create=False) as records:
        old, new = records.get(a), records.get(b)
    check_comparable(old, new)
    comparison = compare_records(old, new)
    f_mm: dict[str, float | None] = {}
    for params_of, first in (("A", old), ("B", new)):
        for poses_of, second in (("A", old), ("B", new)):
            f = None if second.poses is None else objective_mm(first.parameters, second.poses)
            f_mm[f"params_{params_of}_on_poses_{poses_of}_mm"] = f
    return Compared(comparison, f_mm)


def objective_mm(parameters: np.ndarray, poses: PoseData) -> float:
    """F of ``parameters`` on ``poses`` (mm)."""
    return float(objective(parameters, poses)[0])
