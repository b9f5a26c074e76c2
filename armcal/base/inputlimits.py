"""The limits on what armcal reads, checked before a parser sees the text.

A small file could exhaust the machine: tomllib's cost grows with the square of a dotted key's
parts (one key of 100,000 parts, 200 KB, grew ``verify --params`` to 24 GB), and Python's
``int()`` of a 4300-digit number fails with a message holding it whole. Each kind of file has a
size limit (:data:`MAX_BYTES`) and every parsed structure limits on depth, dotted-key parts, key
length, string length and integer digits (:data:`LIMITS`), far above anything armcal writes or
a person types. Over a limit is an :class:`InputLimitError` naming the limit and the line,
never echoing the value (``docs/formats.md``, "Input limits").
"""

from __future__ import annotations

import re
from pathlib import Path

from armcal.base.errors import DataFileError

_MiB = 1024 * 1024

#: Largest file read, by kind (bytes). A journal or pose file of a million poses is ~150 MB.
MAX_BYTES = {"pose file": 256 * _MiB, "journal": 256 * _MiB, "TOML": 4 * _MiB}

#: Limits of a parsed structure.
MAX_DEPTH = 32
MAX_KEY_PARTS = 16
MAX_KEY_CHARS = 256
MAX_STRING_CHARS = 64 * 1024
MAX_DIGITS = 100
#: A pose file's line (a pose is about 100 characters).
MAX_CSV_LINE_CHARS = 64 * 1024

LIMITS = {
    "depth": MAX_DEPTH,
    "dotted-key parts": MAX_KEY_PARTS,
    "key characters": MAX_KEY_CHARS,
    "string characters": MAX_STRING_CHARS,
    "digits in a number": MAX_DIGITS,
}


class InputLimitError(DataFileError):
    """A file is over one of armcal's input limits (its size, depth, a key, a string, a number)."""


def _over(path: str | Path, text: str, at: int, what: str, limit: int) -> InputLimitError:
    line = text.count("\n", 0, at) + 1
    return InputLimitError(
        path, f"over armcal's input limit: more than {limit} {what} (docs/formats.md)", line=line
    )


_DIGITS = re.compile(rf"[0-9_]{{{MAX_DIGITS + 1},}}")

_TOML_TOKEN = re.compile(
    r'''(?P<string>"""(?:[^"\\]|\\.|"(?!""))*"""|'\'\''(?:[^']|'(?!''))*'\'\''|"(?:[^"\\\n]|\\.)*"|'[^'\n]*')'''
    r"|(?P<comment>\#[^\n]*)|(?P<word>[A-Za-z0-9_+:-]+)|(?P<space>[ \t]+)|(?P<other>.|\n)",
    re.DOTALL,
)


def _refuse_matches(path: str | Path, text: str, *checks: tuple[re.Pattern[str], str, int]) -> None:
    """:raises InputLimitError: at the first match of a check's pattern (what it counts, and
    its limit)."""
    for pattern, what, limit in checks:
        found = pattern.search(text)
        if found:
            raise _over(path, text, found.start(), what, limit)


def check_toml(path: str | Path, text: str) -> None:
    """Refuse TOML text over :data:`LIMITS`, in one linear pass of its tokens.

    :raises InputLimitError: naming the limit and the line.
    """
    depth = parts = 0
    previous = ""  # the last token that is not a space: a string before '=' or '.' is a key
    for token in _TOML_TOKEN.finditer(text):
        kind, value = token.lastgroup, token.group()
        if kind == "space" or kind == "comment":
            continue
        if kind == "word":
            if _DIGITS.search(value):
                raise _over(path, text, token.start(), "digits in a number", MAX_DIGITS)
            if len(value) > MAX_KEY_CHARS:
                raise _over(path, text, token.start(), "characters in a word", MAX_KEY_CHARS)
        elif kind == "string":
            if len(value) > MAX_STRING_CHARS:
                raise _over(path, text, token.start(), "string characters", MAX_STRING_CHARS)
        elif value == "." or value == "=":
            if len(previous) > MAX_KEY_CHARS + 2:
                raise _over(path, text, token.start(), "key characters", MAX_KEY_CHARS)
            if value == ".":
                parts += 1
                if parts >= MAX_KEY_PARTS:
                    raise _over(path, text, token.start(), "dotted-key parts", MAX_KEY_PARTS)
        elif value in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise _over(path, text, token.start(), "levels of nesting", MAX_DEPTH)
        elif value in "]}":
            depth = max(depth - 1, 0)
        if value != "." and kind != "word" and kind != "string":
            parts = 0
        previous = value


_CSV_LINE = re.compile(rf"[^\n]{{{MAX_CSV_LINE_CHARS + 1},}}")
_JSON_STRING = re.compile(rf'"(?:[^"\\]|\\.){{{MAX_STRING_CHARS + 1},}}"', re.DOTALL)


def check_json(path: str | Path, text: str) -> None:
    """Refuse JSON text over :data:`LIMITS` (key length: as a string's), with regular
    expressions only, so a journal of a million poses is checked in a second.

    :raises InputLimitError: naming the limit and the line.
    """
    _refuse_matches(
        path,
        text,
        (_DIGITS, "digits in a number", MAX_DIGITS),
        (_JSON_STRING, "string characters", MAX_STRING_CHARS),
    )
    brackets = _NOT_BRACKET.sub("", _ANY_JSON_STRING.sub("", text))
    for _ in range(MAX_DEPTH):  # each pass takes away the innermost level
        brackets = _EMPTY_PAIR.sub("", brackets)
    if _EMPTY_PAIR.search(brackets):
        raise too_deep(path)


_ANY_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")
_EMPTY_PAIR = re.compile(r"\[\]|\{\}")


def too_deep(path: str | Path) -> InputLimitError:
    """The error for a structure nested deeper than the parser can follow."""
    return InputLimitError(
        path, f"over armcal's input limit: more than {MAX_DEPTH} levels of nesting"
    )


def check_csv(path: str | Path, text: str) -> None:
    """Refuse a CSV line over :data:`MAX_CSV_LINE_CHARS` or a number over :data:`MAX_DIGITS`.

    :raises InputLimitError: naming the limit and the line.
    """
    _refuse_matches(
        path,
        text,
        (_CSV_LINE, "characters in a line", MAX_CSV_LINE_CHARS),
        (_DIGITS, "digits in a number", MAX_DIGITS),
    )
