"""How figures are written on screen: um with the digits that matter, short plot scales."""

from __future__ import annotations


def um(value_um: float) -> str:
    """A figure in um with the digits that matter (3 or so), never "-0.0"."""
    digits = 0 if abs(value_um) >= 100 else 1 if abs(value_um) >= 10 else 2
    text = f"{value_um:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def scale(value_um: float) -> str:
    """A plot's scale, short: "20um", "10mm"."""
    return f"{value_um / 1000:g}mm" if value_um >= 1000 else f"{value_um:g}um"


def length(value_um: float) -> str:
    """A distance with its unit: um below a millimetre, else mm ("420.6 mm")."""
    return f"{um(value_um)} um" if abs(value_um) < 1000 else f"{value_um / 1000:.1f} mm"


def plural(count: int, noun: str) -> str:
    """``1 pose``, ``2 poses``, ``0 faults``."""
    return f"{count} {noun}{'' if count == 1 else 's'}"
