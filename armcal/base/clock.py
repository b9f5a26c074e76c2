"""Timestamps as every file armcal writes holds them: UTC, whole seconds, ISO 8601 with ``Z``."""

from __future__ import annotations

import datetime as dt


def utc_now() -> str:
    """Now, as ``2026-12-17T08:11:12Z``."""
    return dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")


#: The longest reverification interval (days) armcal takes: ten years.
MAX_INTERVAL_DAYS = 3660


def due_after(utc: str, days: int) -> str:
    """The timestamp ``days`` after ``utc`` (both as :func:`utc_now` writes them): when the
    next reverification of a job recorded at ``utc`` is due.

    :raises ValueError: ``days`` not an integer in 1..:data:`MAX_INTERVAL_DAYS`.
    """
    if isinstance(days, bool) or not isinstance(days, int) or not 1 <= days <= MAX_INTERVAL_DAYS:
        raise ValueError(
            f"the reverification interval must be 1..{MAX_INTERVAL_DAYS} days, got {days!r}"
        )
    then = dt.datetime.strptime(utc, "%Y-%m-%dT%H:%M:%SZ") + dt.timedelta(days)
    return then.strftime("%Y-%m-%dT%H:%M:%SZ")
