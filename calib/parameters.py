"""The 27 MDH parameters: their names, order, units and the five-key table form used in files.

The vector order is the paper's: ``a0..a5, alpha0..alpha5, d1..d6, theta0_1..theta0_6, lx, ly, lz``.
Lengths are in mm and angles in degrees at every interface.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from armcal.base.errors import ConfigError

N_PARAMS = 27
#: Largest magnitude of a length (mm) in any table: 100 m, beyond any arm.
MAX_LENGTH_MM = 1e5

#: The five keys of a profile or parameter table, each with its slice of the vector.
TABLE_KEYS: dict[str, slice] = {
    "a_mm": slice(0, 6),
    "alpha_deg": slice(6, 12),
    "d_mm": slice(12, 18),
    "theta0_deg": slice(18, 24),
    "probe_mm": slice(24, 27),
}

NAMES: tuple[str, ...] = (
    *(f"a{i}" for i in range(6)),
    *(f"alpha{i}" for i in range(6)),
    *(f"d{i}" for i in range(1, 7)),
    *(f"theta0_{i}" for i in range(1, 7)),
    "lx",
    "ly",
    "lz",
)

#: True where the parameter is an angle (degrees), False where it is a length (mm).
IS_ANGLE = np.array([6 <= i < 12 or 18 <= i < 24 for i in range(N_PARAMS)])

UNITS: tuple[str, ...] = tuple("deg" if angle else "mm" for angle in IS_ANGLE)


def index_of(name: str) -> int:
    """Position of a parameter name in the vector; ConfigError listing the names if unknown."""
    try:
        return NAMES.index(name)
    except ValueError:
        raise ConfigError(f"unknown parameter {name!r}; known: {', '.join(NAMES)}") from None


def _finite(value: object) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer beyond any float
        return False


def to_table(x: np.ndarray) -> dict[str, list[float]]:
    """Split a (27,) vector into the five-key table written to files."""
    x = np.asarray(x, dtype=float)
    return {key: [float(v) for v in x[sl]] for key, sl in TABLE_KEYS.items()}


def from_table(table: Mapping[str, object], where: str) -> np.ndarray:
    """Join a five-key table into a (27,) vector, checking keys, lengths and finiteness.

    ``where`` names the table in error messages (e.g. ``"profile.toml [nominal]"``).
    """
    unknown = sorted(set(table) - set(TABLE_KEYS))
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {', '.join(unknown)}; expected {', '.join(TABLE_KEYS)} "
            "(lengths in mm, angles in degrees)"
        )
    x = np.empty(N_PARAMS)
    for key, sl in TABLE_KEYS.items():
        if key not in table:
            raise ConfigError(f"{where}: missing key {key!r}")
        values = table[key]
        size = sl.stop - sl.start
        if not isinstance(values, list) or len(values) != size:
            raise ConfigError(f"{where}: {key} must be a list of {size} numbers")
        for i, v in enumerate(values):
            if not _finite(v):
                raise ConfigError(f"{where}: {key}[{i}] = {v!r} is not a finite number")
        x[sl] = values
    angles = x[IS_ANGLE]
    if np.any(np.abs(angles) > 360.0):
        raise ConfigError(f"{where}: an angle exceeds 360 degrees; angles are in degrees")
    if np.any(np.abs(x[~IS_ANGLE]) > MAX_LENGTH_MM):
        raise ConfigError(f"{where}: a length exceeds {MAX_LENGTH_MM:g} mm; lengths are in mm")
    return x
