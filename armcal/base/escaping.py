"""Outside strings (arm, profile, seat, operator and bar names, file paths, what a database or
an encoder answers) escaped for where they land, one function per context, so no name can
become markup or a command there (``docs/robustness.md``, "Names").

HTML text and attributes use :func:`html.escape`; the TUI's text is :func:`terminal_text` in a
plain ``Content`` (``armcal.tui.widgets.plain``), never markup; these are the other contexts.
"""

from __future__ import annotations

import re

_CSS_SAFE = re.compile(r"[A-Za-z0-9 .,:;_+/()=-]")
#: ASCII's control characters, with and without the newline (the fast path of plain text).
_ASCII_CONTROL = re.compile(r"[\x00-\x09\x0b-\x1f\x7f]")
_ASCII_CONTROL_OR_NEWLINE = re.compile(r"[\x00-\x1f\x7f]")
#: What a spreadsheet takes for the start of a formula in a cell (OWASP's list), and the quote
#: that keeps such a cell text.
_FORMULA_START = frozenset("=+-@\t\r")
_QUOTE = "'"


def terminal_text(text: str, *, lines: bool = True) -> str:
    """``text`` for a terminal: every character that is not printable shown as its escape
    (ESC as ``\\x1b``, CR ``\\r``, BEL ``\\x07``, C1 ``\\x9b``, a bidi override ``\\u202e``),
    never sent raw; ``lines``: newlines kept (a whole message), else escaped too (one name in
    a line of a table). The standard streams pass all they write through it
    (:mod:`armcal.base.streams`), the TUI every text it shows."""
    if text.isascii():
        pattern = _ASCII_CONTROL if lines else _ASCII_CONTROL_OR_NEWLINE
        return pattern.sub(lambda found: _escaped(found.group()), text)
    if (text.replace("\n", "") if lines else text).isprintable():
        return text
    return "".join(c if c.isprintable() or (lines and c == "\n") else _escaped(c) for c in text)


def _escaped(char: str) -> str:
    return repr(char)[1:-1]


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


def csv_cell(text: str) -> str:
    """A text cell (a seat name) for a CSV file armcal writes: one beginning like a formula
    (``=``, ``+``, ``-``, ``@``, tab, CR) gets a leading ``'``, so a spreadsheet shows it as
    text (``=HYPERLINK(...)`` as a seat name ran as a formula). So does one beginning with
    ``'`` and such a character, so :func:`from_csv_cell` reads every cell back exactly."""
    marked = text[:1] in _FORMULA_START or (text[:1] == _QUOTE and text[1:2] in _QUOTED)
    return _QUOTE + text if marked else text


def from_csv_cell(cell: str) -> str:
    """The text :func:`csv_cell` wrote: its leading ``'`` dropped when one was added."""
    return cell[1:] if cell[:1] == _QUOTE and cell[1:2] in _QUOTED else cell


#: The characters after a leading ``'`` that mean :func:`csv_cell` added it.
_QUOTED = _FORMULA_START | {_QUOTE}
