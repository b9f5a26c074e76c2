"""Numbers printed as figures: never ``-0.00`` (a value that rounds to zero shows as zero) and
never ``nan`` or ``inf`` (shown as ``n/a``): an operator reads the text, not the float."""

from __future__ import annotations

import math


def figure(value: float, spec: str) -> str:
    """``value`` formatted with ``spec`` (``"+.2f"``), a rounded negative zero without its minus."""
    if not math.isfinite(value):
        return "n/a"
    text = format(value, spec)
    if float(text.lstrip("+")) == 0.0:
        text = format(0.0, spec)
    return text
