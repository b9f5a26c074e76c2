"""What was recorded: the calibrations and verifications in the records database, and two of
them compared. Apart from :mod:`armcal.api.jobs`, so ``armcal history`` loads no identification
(no scipy: ``bench/startup.py``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from armcal.base.clock import due_after, utc_now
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


#: A reverification due within this many days is "due" (after it, "overdue").
DUE_SOON_DAYS = 30


def due_list(records: list[Record], now: str | None = None) -> list[dict]:
    """Per arm (name and encoder serials): its last calibration and reverification, when the
    next reverification is due (the latest record that says) and its ``status``: ``overdue``,
    ``due`` (within :data:`DUE_SOON_DAYS`), ``not due``, or ``no due date``."""
    now = now or utc_now()
    arms: dict[tuple, dict] = {}
    for r in records:  # oldest first
        key = (r.arm, r.encoder_serials)
        arm = arms.setdefault(
            key,
            {
                "arm": r.arm,
                "encoder_serials": None if r.encoder_serials is None else list(r.encoder_serials),
                "last_calibration": None,
                "last_reverification": None,
                "due_utc": None,
            },
        )
        if r.kind in ("calibration", "reverification"):
            arm[f"last_{r.kind}"] = {"id": r.id, "recorded_utc": r.recorded_utc, "passed": r.passed}
        if isinstance(r.figures.get("due_utc"), str):
            arm["due_utc"] = r.figures["due_utc"]
    soon = due_after(now, DUE_SOON_DAYS)
    for arm in arms.values():
        due = arm["due_utc"]
        arm["status"] = (
            "no due date"
            if due is None
            else "overdue"
            if due < now
            else "due"
            if due <= soon
            else "not due"
        )
    return list(arms.values())
