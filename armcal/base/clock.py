"""Timestamps as every file armcal writes holds them: UTC, whole seconds, ISO 8601 with ``Z``."""

from __future__ import annotations

import datetime as dt


def utc_now() -> str:
    """Now, as ``2026-12-17T08:11:12Z``."""
    return dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")
