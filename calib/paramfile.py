"""The parameter file the arm's controller loads (TOML), written so that a crash cannot tear it.

Format::

    [arm]
    name = "table1"
    [parameters]        # the five keys of a profile table: a_mm, alpha_deg, d_mm, theta0_deg,
    a_mm = [...]        # probe_mm (lengths mm, angles degrees)
    [identification]    # how the values were obtained
    algorithm = "mcso+lm"
    objective_before_mm = 4.2
    objective_after_mm = 0.018
    pose_count = 120
    data_sha256 = "..."
    date = "2026-12-12T05:00:00Z"
    [identification.predicted_accuracy]   # armcal.calib.volumetric: 2 sigma at workspace test
    points worst_point_2sigma_um = 4.9
    worst_length_2sigma_um = 28.5         # or lengths = "not calibrated: ..." (scale held)

Further tables (a simulation's truth adds ``[simulation]``) are kept as they are. Writing goes
through a temporary file in the same folder, fsync and rename, and keeps the previous file as
``<name>.bak``.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w

from armcal.base.atomicfile import atomic_write_bytes
from armcal.base.clock import utc_now
from armcal.base.errors import ArmcalError, DataFileError
from armcal.base.inputfiles import printable_name, read_toml
from armcal.calib.parameters import from_table, to_table


@dataclass
class ParameterFile:
    """Contents of a parameter file: ``parameters`` is the (27,) vector in mm and degrees."""

    parameters: np.ndarray
    arm_name: str
    identification: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    def to_toml(self) -> str:
        doc = {
            "arm": {"name": self.arm_name},
            "parameters": to_table(self.parameters),
            "identification": {"date": utc_now(), **self.identification},
            **self.extra,
        }
        return tomli_w.dumps(doc)


def write_parameter_file(path: str | Path, content: ParameterFile) -> Path | None:
    """Write atomically, keeping the previous file as ``<path>.bak``; returns the backup path."""
    return atomic_write_bytes(path, parameter_bytes(content, path), backup=True)


def parameter_bytes(content: ParameterFile, path: str | Path) -> bytes:
    """The file's bytes, read back first: never write what could not be read back."""
    data = content.to_toml().encode()
    read_parameter_text(data.decode(), str(path))
    return data


def read_parameter_file(path: str | Path) -> ParameterFile:
    """Read and validate a parameter file (shape, units by key name, finiteness).

    Raises:
        DataFileError: missing file, bad TOML, or a missing/malformed table or value.
    """
    return _from_doc(read_toml(path), str(path))


def read_parameter_text(text: str, where: str) -> ParameterFile:
    return _from_doc(tomllib.loads(text), where)


def _from_doc(doc: dict, where: str) -> ParameterFile:
    try:
        arm = doc.get("arm")
        if not isinstance(arm, dict) or not isinstance(arm.get("name"), str):
            raise DataFileError(where, "needs an [arm] table with a name")
        if not isinstance(doc.get("parameters"), dict):
            raise DataFileError(where, "missing table [parameters]")
        x = from_table(doc["parameters"], "[parameters]")
    except DataFileError:
        raise
    except ArmcalError as err:
        raise DataFileError(where, str(err)) from err
    if not printable_name(arm["name"]):
        name = arm["name"]
        raise DataFileError(where, f"[arm] name {name!r}: empty, or holds control characters")
    identification = doc.get("identification", {})
    if not isinstance(identification, dict):
        raise DataFileError(
            where, f"[identification] must be a table, got {type(identification).__name__}"
        )
    for key, kind in IDENTIFICATION_TYPES.items():
        if key in identification and not isinstance(identification[key], kind):
            raise DataFileError(where, f"[identification] {key} must be a {kind.__name__}")
    extra = {k: v for k, v in doc.items() if k not in ("arm", "parameters", "identification")}
    return ParameterFile(np.asarray(x), arm["name"], dict(identification), extra)


#: The types of the ``[identification]`` keys armcal reads back.
IDENTIFICATION_TYPES: dict[str, type] = {
    "data_sha256": str,
    "algorithm": str,
    "length_references_mm": dict,
    "held_fixed": list,
    "excluded_poses": list,
}
