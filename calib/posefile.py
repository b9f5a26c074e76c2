"""Pose files (CSV): the sensor readings of each captured pose and the seat it was taken in.

Format: a header row, then one pose per row. Columns ``theta1`` .. ``theta6`` (sensor readings,
degrees) are required; ``seat`` (seat label, e.g. A, B) is optional, all poses belong to seat
``A`` when it is absent (``cone``, its name in files of armcal 0.1, is still read); other
columns are ignored. Blank lines are skipped. A pose given twice exactly (the same readings
in the same seat) is refused naming both lines: copies are not evidence, and a file repeated
10 times turned a FAIL into a PASS. A reading is a
plain decimal number (``-12.5``, ``1e-3``): Python's extras (``1_0``, ``inf``, ``nan``, other
scripts' digits) are refused. Anything else malformed is refused with the file, line and column
named. A seat label that begins like a spreadsheet formula (``=``, ``+``, ``-``, ``@``) is
written with a leading ``'`` and read back without it (:func:`armcal.base.escaping.csv_cell`).
"""

from __future__ import annotations

import csv
import io
import math
import re
from pathlib import Path

import numpy as np

from armcal.base.atomicfile import atomic_write_bytes
from armcal.base.errors import DataFileError
from armcal.base.escaping import csv_cell, from_csv_cell
from armcal.base.inputfiles import printable_name, read_input_text
from armcal.base.inputlimits import check_csv
from armcal.calib.posedata import READING_LIMIT_DEG, PoseData
from armcal.calib.repeats import copies_message, exact_copies

THETA_COLUMNS = tuple(f"theta{i}" for i in range(1, 7))
SEAT_COLUMN = "seat"
#: The seat column's name in pose files written before it was called seat.
OLD_SEAT_COLUMN = "cone"
#: A plain decimal number, as a pose file and every numeric option take it.
PLAIN_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)


def read_poses(path: str | Path) -> PoseData:
    """Read a pose file. Raises DataFileError naming the file, line and column of a fault."""
    text = read_input_text(path, "pose file")
    check_csv(path, text)
    rows = csv.reader(io.StringIO(text))
    try:
        return _read_rows(path, rows)
    except csv.Error as err:
        raise DataFileError(path, f"not a readable CSV: {err}", line=rows.line_num) from None


def _read_rows(path: str | Path, rows) -> PoseData:
    header = _read_header(path, rows)
    columns = {name: i for i, name in enumerate(header)}
    seat_column = OLD_SEAT_COLUMN if SEAT_COLUMN not in columns else SEAT_COLUMN
    readings, seats, lines = [], [], []
    for row in rows:
        line = rows.line_num
        if not any(cell.strip() for cell in row):
            continue
        readings.append([_reading(path, line, name, row, columns[name]) for name in THETA_COLUMNS])
        lines.append(line)
        if seat_column in columns:
            seat = _cell(path, line, seat_column, row, columns[seat_column])
            if not printable_name(seat):  # a quoted newline broke the history table
                why = f"seat label {seat!r} holds control characters"
                raise DataFileError(path, why, line=line, column=seat_column)
            seats.append(from_csv_cell(seat))
    if not readings:
        raise DataFileError(path, "no poses after the header row", line=rows.line_num or 1)
    copies = exact_copies(readings, seats or None)
    if copies:
        raise DataFileError(path, copies_message(copies, [f"line {n}" for n in lines]))
    return PoseData(np.array(readings), np.array(seats) if seats else None)


def _read_header(path: str | Path, rows) -> list[str]:
    for row in rows:
        if any(cell.strip() for cell in row):
            header = [cell.strip() for cell in row]
            break
    else:
        raise DataFileError(path, "empty file: expected a header row with theta1..theta6", line=1)
    line = rows.line_num
    seen = set()
    for name in header:
        if name in seen:
            raise DataFileError(path, "duplicate column in the header", line=line, column=name)
        seen.add(name)
    missing = [name for name in THETA_COLUMNS if name not in seen]
    if missing:
        raise DataFileError(
            path, f"missing required column(s) {', '.join(missing)} in the header", line=line
        )
    return header


def _cell(path, line: int, name: str, row: list[str], index: int) -> str:
    if index >= len(row) or not row[index].strip():
        raise DataFileError(path, "missing value", line=line, column=name)
    return row[index].strip()


def _number(path, line: int, name: str, row: list[str], index: int) -> float:
    cell = _cell(path, line, name, row, index)
    value = float(cell) if PLAIN_NUMBER.fullmatch(cell) else math.nan
    if math.isnan(value) and cell.lower().lstrip("+-") not in ("nan", "inf", "infinity"):
        shown = cell if len(cell) <= 40 else cell[:40] + "..."
        raise DataFileError(path, f"{shown!r} is not a number", line=line, column=name)
    if not math.isfinite(value):
        raise DataFileError(path, f"{cell!r} is not a finite number", line=line, column=name)
    return value


def _reading(path, line: int, name: str, row: list[str], index: int) -> float:
    value = _number(path, line, name, row, index)
    if abs(value) > READING_LIMIT_DEG:
        raise DataFileError(
            path,
            f"{value:.12g} degrees is not a reading: an absolute encoder reports "
            f"-{READING_LIMIT_DEG:g} to {READING_LIMIT_DEG:g}",
            line=line,
            column=name,
        )
    return value


def format_poses(data: PoseData) -> str:
    """The pose file text of ``data``: each reading in the shortest form that reads back as the
    same double, so the file's poses have the ``data_sha256`` of the poses written."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([*THETA_COLUMNS, SEAT_COLUMN])
    for reading, seat in zip(data.readings_deg, data.seats, strict=True):
        writer.writerow([repr(float(v)) for v in reading] + [csv_cell(str(seat))])
    return out.getvalue()


def write_poses(path: str | Path, data: PoseData) -> None:
    """Write a pose file atomically (no backup: pose files are data, not configuration)."""
    atomic_write_bytes(path, format_poses(data).encode(), backup=False)
