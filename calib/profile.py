"""Arm profiles: an arm's nominal MDH parameters and the search bounds, from TOML.

Format (lengths mm, angles degrees)::

    [arm]
    name = "table1"
    tol_point_mm = 0.025  # optional: the largest deviation per seat a calibration may leave
    volume = "shell:0,0,150,0,900"  # optional: where the predicted accuracy is claimed
    [nominal]          # also [lower], [upper] and [tolerance], each with the same five keys
    a_mm = [6 values]  # a0..a5
    alpha_deg = [6]    # alpha0..alpha5
    d_mm = [6]         # d1..d6
    theta0_deg = [6]   # theta0_1..theta0_6
    probe_mm = [3]     # lx, ly, lz

``[lower]`` and ``[upper]`` are the optimiser's search bounds, far wider than any real arm's
deviation. ``[tolerance]`` (optional) is the manufacturing tolerance of each parameter, a +-
half width read as 2 sigma: the plausible deviation of a parameter the data cannot identify,
which the accuracy prediction carries as a bias (docs/volumetric.md). Without it, 2 % of the
search half width (1 % as 1 sigma). The volume syntax is :func:`armcal.calib.volume.parse_volume`'s.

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
from armcal.calib.volume import parse_volume

DEFAULT_PROFILE = "table1"
#: Without a [tolerance] table, the tolerance (2 sigma) taken as this share of the half width.
NO_TOLERANCE_SHARE = 0.01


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
    #: Manufacturing tolerance per parameter (27,), +- read as 2 sigma (mm, deg).
    tolerance: np.ndarray | None = None
    #: The volume the predicted accuracy is claimed over (``parse_volume`` text; None: the reach).
    volume: str | None = None

    @property
    def half_width(self) -> np.ndarray:
        return (self.upper - self.lower) / 2.0

    @property
    def deviation_sigma(self) -> np.ndarray:
        """(27,) 1 sigma plausible deviation of each parameter from nominal: half the
        tolerance, or 1 % of the search half width without a ``[tolerance]`` table."""
        if self.tolerance is None:
            return NO_TOLERANCE_SHARE * self.half_width
        return self.tolerance / 2.0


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
    tolerance = None
    if "tolerance" in doc:
        if not isinstance(doc["tolerance"], dict):
            raise ConfigError(f"{source}: [tolerance] must be a table")
        tolerance = from_table(doc["tolerance"], f"{source} [tolerance]")
        bad = np.flatnonzero(~(tolerance > 0) | (tolerance > 2 * (upper - lower) + 1e-9))
        if bad.size:
            raise ConfigError(
                f"{source}: [tolerance] must be positive and within the bounds' width for "
                f"{_names(bad)}"
            )
    if "specification" in doc:  # armcal reverify's settings (docs/iso10360.md)
        check_specification(doc["specification"], source)
    volume = arm.get("volume")
    if volume is not None:
        if not isinstance(volume, str):
            raise ConfigError(f"{source}: [arm] volume must be a string like 'box:...'")
        parse_volume(volume, f"{source}: [arm] volume")
    return ArmProfile(name, nominal, lower, upper, source, tol, tolerance, volume)


def _names(indices: np.ndarray) -> str:
    return ", ".join(NAMES[i] for i in indices)
