"""How figures are written on screen: um with the digits that matter, short plot scales, and
lines wrapped without parting a figure from its unit."""

from __future__ import annotations

import re
import textwrap

#: Holds a kept group together through :func:`textwrap.wrap` (which breaks at plain spaces).
_NBSP = "\u00a0"
_NUM = r"-?\d[\d.,]*(?:/\d[\d.,]*)?"
_UNIT = r"(?:um|mm|mdeg|deg|%|ms|s|min|poses?)(?!\w)"
#: What a line is never broken inside: a parenthesised share ("(95 % bound)"), a bar and its
#: length ("C-B = 300 mm"), a figure with its unit, or a comparison of two ("7.97 < 8 um").
_KEEP = re.compile(
    rf"\(\d+ % [a-z ]{{0,12}}\)|\b\w+-\w+ = {_NUM} mm|(?:{_NUM} (?:<=|>=|<|>|=) )?{_NUM} {_UNIT}"
)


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


def wrap(text: str, width: int) -> list[str]:
    """``text`` (lines) wrapped to ``width`` columns, a line's continuations indented two more
    than it, never broken inside a figure and its unit, a comparison or a bar's length."""
    out: list[str] = []
    for line in text.split("\n"):
        indent = line[: len(line) - len(line.lstrip())]
        kept = _KEEP.sub(lambda m: m.group(0).replace(" ", _NBSP), line)
        lines = textwrap.wrap(
            kept, max(width, 20), subsequent_indent=indent + "  ", break_on_hyphens=False
        )
        out += [w.replace(_NBSP, " ") for w in lines] or [""]
    return out
