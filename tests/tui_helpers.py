"""Waiting in Pilot tests for something the app's workers bring about."""

from __future__ import annotations

import pytest

#: Pilot pauses before a wait gives up: a guard against a hang, not a timing assertion.
MAX_PAUSES = 400
PAUSE_S = 0.05


async def until(pilot, condition, what: str):
    """Let the app run until ``condition()`` is truthy; returns its value."""
    for _ in range(MAX_PAUSES):
        value = condition()
        if value:
            return value
        await pilot.pause(PAUSE_S)
    pytest.fail(f"never happened: {what}")
