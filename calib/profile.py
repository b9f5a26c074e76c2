"""Arm profiles: an arm's nominal MDH parameters and the search bounds, from TOML.

Format (lengths mm, angles degrees)::

    [arm]
    name = "table1"
    tol_point_mm = 0.025  # optional: the largest deviation per seat a calibration may leave
    [nominal]          # also [lower] and [upper], each with the same five keys
    a_mm = [6 values]  # a0..a5
    alpha_deg = [6]    # alpha0..alpha5
    d_mm = [6]         # d1..d6
    theta0_deg = [6]   # theta0_1..theta0_6
    probe_mm = [3]     # lx, ly, lz

The Table 1 arm with the Table 2 bounds ships as the default profile.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from armcal.base.errors import ConfigError
from armcal.base.inputfiles import printable_name, read_toml
from armcal.calib.iso10360 import check_specification
from armcal.calib.parameters import NAMES, from_table

DEFAULT_PROFILE = "table1"


@dataclass(frozen=True)
class ArmProfile:
    """An arm: ``nominal``, ``lower`` and ``upper`` are (27,) vectors in mm and degrees."""

    name: str
    nominal: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    source: str
    #: The largest deviation from a seat's mean (mm) a calibration may leave (None: not set).
    tol_point_mm: float | None = None

    @property
    def half_width(self) -> np.ndarray:
        return (self.upper - self.lower) / 2.0


def load_profile(path: str | Path | None = None) -> ArmProfile:
    """Load the profile at ``path``, or the packaged default (the Table 1 arm) when None.

    Raises:
        DataFileError: the file is missing or not TOML.
        ConfigError: a table or key is missing or malformed, or nominal lies outside the bounds.
    """
    if path is None:
        ref = resources.files("armcal.calib.profiles") / f"{DEFAULT_PROFILE}.toml"
        with resources.as_file(ref) as real:
            return profile_from_dict(read_toml(real), source=f"builtin:{DEFAULT_PROFILE}")
    return profile_from_dict(read_toml(path), source=str(path))


def profile_from_dict(doc: dict, source: str) -> ArmProfile:
    arm = doc.get("arm")
    if not isinstance(arm, dict) or not isinstance(arm.get("name"), str):
        raise ConfigError(f"{source}: needs an [arm] table with a name")
    tables = {}
    for key in ("nominal", "lower", "upper"):
        if not isinstance(doc.get(key), dict):
            raise ConfigError(f"{source}: missing table [{key}]")
        tables[key] = from_table(doc[key], f"{source} [{key}]")
    nominal, lower, upper = tables["nominal"], tables["lower"], tables["upper"]
    bad = np.flatnonzero(lower > upper)
    if bad.size:
        raise ConfigError(f"{source}: lower bound above upper bound for {_names(bad)}")
    outside = np.flatnonzero((nominal < lower) | (nominal > upper))
    if outside.size:
        raise ConfigError(f"{source}: nominal lies outside its own bounds for {_names(outside)}")
    tol = arm.get("tol_point_mm")
    number = isinstance(tol, int | float) and not isinstance(tol, bool)
    if tol is not None and not (number and 0 < tol <= 100.0):  # nan and inf fail too
        raise ConfigError(
            f"{source}: [arm] tol_point_mm must be a positive number up to 100 (mm): {tol!r}"
        )
    name = arm["name"]
    if not printable_name(name):
        raise ConfigError(f"{source}: [arm] name {name!r}: empty, or holds control characters")
    if "specification" in doc:  # armcal reverify's settings (docs/iso10360.md)
        check_specification(doc["specification"], source)
    return ArmProfile(name, nominal, lower, upper, source, tol)


def _names(indices: np.ndarray) -> str:
    return ", ".join(NAMES[i] for i in indices)
