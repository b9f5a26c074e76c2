"""The volume a predicted accuracy is claimed over: the arm's whole reach, a box, or a sphere
and shell.

Text form (mm, base frame), as ``--volume`` and a profile's ``[arm] volume`` take it:

- ``reach``: everywhere the arm reaches (the default);
- ``box:X0,Y0,Z0,X1,Y1,Z1``: the axis-aligned box between two corners;
- ``shell:CX,CY,CZ,R0,R1``: between radii R0 and R1 of a centre (R0 = 0: a sphere).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armcal.base.errors import ConfigError

REACH = "reach"
#: Coverage of the printed bounds unless the caller names another (here, not in
#: :mod:`armcal.calib.volumetric`, so that a parser's default loads no scipy).
COVERAGE = 0.95
_SIZES = {"box": 6, "shell": 5}


@dataclass(frozen=True)
class Volume:
    """``kind`` is ``reach``, ``box`` or ``shell``; ``values`` as in the module docstring."""

    kind: str = REACH
    values: tuple[float, ...] = ()

    def contains(self, points_mm: np.ndarray) -> np.ndarray:
        """(N,) True where a point (N, 3) lies in the volume."""
        p = np.asarray(points_mm, dtype=float)
        if self.kind == "box":
            lo, hi = np.array(self.values[:3]), np.array(self.values[3:])
            return np.all((p >= np.minimum(lo, hi)) & (p <= np.maximum(lo, hi)), axis=1)
        if self.kind == "shell":
            r = np.linalg.norm(p - np.array(self.values[:3]), axis=1)
            return (r >= self.values[3]) & (r <= self.values[4])
        return np.ones(len(p), dtype=bool)

    def text(self) -> str:
        """The volume as ``parse_volume`` reads it."""
        if self.kind == REACH:
            return REACH
        return f"{self.kind}:" + ",".join(f"{v:g}" for v in self.values)

    def describe(self) -> str:
        """The volume in words, for a summary and the certificate."""
        v = self.values
        if self.kind == "box":
            return (
                f"the box from ({v[0]:g}, {v[1]:g}, {v[2]:g}) to ({v[3]:g}, {v[4]:g}, {v[5]:g}) mm"
            )
        if self.kind == "shell":
            where = f"of ({v[0]:g}, {v[1]:g}, {v[2]:g}) mm"
            if v[3] == 0:
                return f"the sphere of radius {v[4]:g} mm {where}"
            return f"the shell from {v[3]:g} to {v[4]:g} mm {where}"
        return "the arm's whole reach"


def parse_volume(text: str, what: str = "--volume") -> Volume:
    """A :class:`Volume` from its text form.

    Raises:
        ConfigError: not one of the forms, a number missing or not finite, a shell's radii not
            0 <= R0 < R1, a box of no extent.
    """
    kind, _, rest = text.strip().partition(":")
    kind = kind.strip().lower()
    if kind == REACH and not rest:
        return Volume()
    if kind not in _SIZES:
        raise ConfigError(
            f"{what} {text!r}: use 'reach', 'box:X0,Y0,Z0,X1,Y1,Z1' or 'shell:CX,CY,CZ,R0,R1' (mm)"
        )
    try:
        values = tuple(float(v) for v in rest.split(","))
    except ValueError:
        values = ()
    if len(values) != _SIZES[kind] or not all(np.isfinite(values)):
        raise ConfigError(f"{what} {text!r}: {kind} needs {_SIZES[kind]} finite numbers (mm)")
    if kind == "shell" and not 0 <= values[3] < values[4]:
        raise ConfigError(f"{what} {text!r}: a shell needs radii 0 <= R0 < R1")
    if kind == "box" and any(values[i] == values[i + 3] for i in range(3)):
        raise ConfigError(f"{what} {text!r}: the box has no extent along an axis")
    return Volume(kind, values)
