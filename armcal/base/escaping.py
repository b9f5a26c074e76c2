"""Outside strings (arm, profile, seat, operator and bar names, file paths) escaped for where
they land, one function per context, so no name can become markup there.

HTML text and attributes use :func:`html.escape`; these are the contexts it does not cover.
"""

from __future__ import annotations

import re

_CSS_SAFE = re.compile(r"[A-Za-z0-9 .,:;_+/()=-]")


def css_string(text: str) -> str:
    """``text`` as a CSS string literal: every character but letters, digits and plain
    punctuation as a hex escape, a newline as CSS's line break (``\\a``). Inside ``<style>``,
    ``</style><script>`` in an arm name became a live script: ``<`` is ``\\3c`` here."""
    return '"' + "".join(c if _CSS_SAFE.fullmatch(c) else f"\\{ord(c):x} " for c in text) + '"'


def plot_text(text: str) -> str:
    """``text`` for a matplotlib label: ``$`` would start its mathtext (``$\\frac{}{}$`` in a
    seat name drew a fraction, or failed the report)."""
    return text.replace("$", r"\$")


def brief(text: str, limit: int = 40, *, quoted: bool = True) -> str:
    """``text`` for a message on the terminal, cut to ``limit`` characters (a 4300-digit option
    was echoed whole); ``quoted``: as ``repr``, its control characters escaped (unquoted only
    for text already checked to be plain, a number)."""
    show = repr if quoted else str
    return show(text) if len(text) <= limit else show(text[:limit]) + f"... ({len(text)} chars)"
