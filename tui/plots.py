"""Pictures drawn with text: Braille scatter plots and block-character histograms.

Pure functions from numbers to lines of text (no Textual), so they are tested and drawn the
same at any terminal size. A Braille character is a 2 x 4 grid of dots; a block histogram uses
the eight heights of U+2581..U+2588 per row.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Bit of the dot at (column, row) of a Braille cell (Unicode's numbering of the 8 dots).
_BRAILLE_BITS = np.array([[0x01, 0x02, 0x04, 0x40], [0x08, 0x10, 0x20, 0x80]])
_BLOCKS = " ▁▂▃▄▅▆▇█"


def braille_scatter(
    x: np.ndarray, y: np.ndarray, width: int, height: int, half_range: float
) -> list[str]:
    """``height`` lines of ``width`` Braille cells plotting (x, y) in the square
    [-half_range, half_range]^2, y up; points outside are clipped to the edge."""
    cols, rows = 2 * width, 4 * height
    grid = np.zeros((height, width), dtype=int)
    if len(x) and half_range > 0:
        u = np.clip(((np.asarray(x) / half_range + 1) / 2 * cols).astype(int), 0, cols - 1)
        v = np.clip(((1 - np.asarray(y) / half_range) / 2 * rows).astype(int), 0, rows - 1)
        np.bitwise_or.at(grid, (v // 4, u // 2), _BRAILLE_BITS[u % 2, v % 4])
    return ["".join(chr(0x2800 + int(b)) for b in row) for row in grid]


def framed(lines: Sequence[str], title: str) -> list[str]:
    """``lines`` in a light box with ``title`` on its top edge."""
    width = max(len(line) for line in lines)
    top = f"┌{title[:width]:─<{width}}┐"
    return [top, *(f"│{line:<{width}}│" for line in lines), f"└{'─' * width}┘"]


def block_histogram(values: np.ndarray, bins: int, height: int, top: float) -> list[str]:
    """``height`` lines of ``bins`` columns: the count of ``values`` in each of ``bins`` equal
    bins of [0, top], scaled so the fullest bin fills the height."""
    counts, _ = np.histogram(np.clip(values, 0, top), bins=bins, range=(0.0, top))
    levels = np.zeros(bins, dtype=int) if counts.max() == 0 else counts * 8 * height // counts.max()
    lines = []
    for row in range(height - 1, -1, -1):
        fill = np.clip(levels - 8 * row, 0, 8)
        lines.append("".join(_BLOCKS[int(f)] for f in fill))
    return lines


def nice_ceiling(value: float) -> float:
    """The smallest of 1, 2, 5 times a power of ten that is at least ``value`` (> 0)."""
    if value <= 0:
        return 1.0
    power = 10.0 ** np.floor(np.log10(value))
    return float(next(m * power for m in (1, 2, 5, 10) if m * power >= value * (1 - 1e-12)))


def side_by_side(blocks: Sequence[Sequence[str]], gap: int = 2) -> list[str]:
    """Blocks of lines placed left to right, each padded to its widest line."""
    height = max(len(b) for b in blocks)
    widths = [max(len(line) for line in b) for b in blocks]
    rows = []
    for i in range(height):
        cells = [f"{b[i] if i < len(b) else '':<{w}}" for b, w in zip(blocks, widths, strict=True)]
        rows.append((" " * gap).join(cells).rstrip())
    return rows
