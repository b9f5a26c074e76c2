"""The ``[encoders]`` TOML section and the per-joint settings, parsed and validated here only.

Constructors of the backends call :func:`joint_scaling` and :func:`joint_ids` on their keyword
arguments, and :func:`load_config` turns a TOML file into ``(backend, kwargs)`` for
:func:`drivers.open_source`, so a file and a Python call are checked by the same code.

The section (see ``docs/drivers.md`` and ``drivers/examples/*.toml``)::

    [encoders]
    transport = "can"                 # or "serial"
    counts_per_rev = 524288           # one number or six; CAN: omit to read 0x6001 by SDO
    direction = [1, -1, 1, 1, -1, 1]  # +1 or -1 per joint
    offset_deg = [0.0, 90.0, 0, 0, 0, 0]

    [encoders.can]                    # keyword arguments of CanEncoderSource
    interface = "socketcan"           # any python-can interface name, passed through
    channel = "can0"
    node_ids = [1, 2, 3, 4, 5, 6]
    sync_rate_hz = 200.0
    [encoders.can.bus]                # extra python-can Bus() arguments, passed through
    bitrate = 1000000

    [encoders.serial]                 # keyword arguments of ModbusEncoderSource
    port = "/dev/ttyUSB0"             # a device, a pty or any pyserial URL
    baudrate = 115200
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from armcal.errors import ConfigError, DataFileError
from drivers.base import N_JOINTS, JointScaling

TRANSPORTS = ("can", "serial")
_COMMON_KEYS = {"transport", "counts_per_rev", "direction", "offset_deg"}
_CAN_KEYS = {
    "interface",
    "channel",
    "node_ids",
    "sync_rate_hz",
    "sync_counter_overflow",
    "sync_window_s",
    "heartbeat_timeout_s",
    "sdo_timeout_s",
    "start_nodes",
    "bus",
}
_SERIAL_KEYS = {
    "port",
    "baudrate",
    "parity",
    "stopbits",
    "addresses",
    "register",
    "width_bits",
    "word_order",
    "status_offset",
    "alarm_mask",
    "warning_mask",
    "response_timeout_s",
}


def _per_joint(name: str, value: Any, kind: type) -> tuple:
    values = list(value) if isinstance(value, Sequence) and not isinstance(value, str) else None
    if values is None:
        values = [value] * N_JOINTS
    if len(values) != N_JOINTS:
        raise ConfigError(f"{name} needs one value or {N_JOINTS}, got {len(values)}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, kind | int):
            raise ConfigError(f"{name} values must be numbers, got {v!r}")
    return tuple(kind(v) for v in values)


def joint_scaling(
    counts_per_rev: int | Sequence[int],
    direction: int | Sequence[int] = 1,
    offset_deg: float | Sequence[float] = 0.0,
) -> JointScaling:
    """Validate the counts-to-degrees settings (one value for all joints, or six)."""
    cpr = _per_joint("counts_per_rev", counts_per_rev, int)
    if any(c < 2 for c in cpr):
        raise ConfigError(f"counts_per_rev must be at least 2, got {cpr}")
    sign = _per_joint("direction", direction, int)
    if any(s not in (1, -1) for s in sign):
        raise ConfigError(f"direction must be +1 or -1 per joint, got {sign}")
    return JointScaling(cpr, sign, _per_joint("offset_deg", offset_deg, float))


def joint_ids(name: str, ids: Sequence[int], low: int, high: int) -> tuple[int, ...]:
    """Six distinct node IDs or addresses in ``low..high``."""
    ids = tuple(ids)
    if len(ids) != N_JOINTS or len(set(ids)) != N_JOINTS:
        raise ConfigError(f"{name} needs {N_JOINTS} distinct values, got {list(ids)}")
    if any(isinstance(i, bool) or not isinstance(i, int) or not low <= i <= high for i in ids):
        raise ConfigError(f"{name} must be integers in {low}..{high}, got {list(ids)}")
    return ids


def positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise ConfigError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def parse_section(section: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """``[encoders]`` as a dict -> ``(backend, kwargs)``; unknown keys are refused by name."""
    unknown = set(section) - _COMMON_KEYS - set(TRANSPORTS)
    if unknown:
        raise ConfigError(f"unknown key(s) in [encoders]: {', '.join(sorted(unknown))}")
    transport = section.get("transport")
    if transport not in TRANSPORTS:
        raise ConfigError(f"[encoders] transport must be one of {TRANSPORTS}, got {transport!r}")
    sub = dict(section.get(transport, {}))
    allowed = _CAN_KEYS if transport == "can" else _SERIAL_KEYS
    unknown = set(sub) - allowed
    if unknown:
        raise ConfigError(f"unknown key(s) in [encoders.{transport}]: {', '.join(sorted(unknown))}")
    kwargs: dict[str, Any] = {
        k: section[k] for k in ("counts_per_rev", "direction", "offset_deg") if k in section
    }
    bus_options = sub.pop("bus", {})
    kwargs.update(sub)
    kwargs.update(bus_options)
    return transport, kwargs


def load_config(path: str | Path) -> tuple[str, dict[str, Any]]:
    """Read the ``[encoders]`` section of a TOML file.

    :raises DataFileError: the file is missing or not TOML, or has no ``[encoders]`` section.
    :raises ConfigError: a key is unknown or a value invalid.
    """
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except OSError as err:
        raise DataFileError(path, f"cannot read: {err.strerror}") from err
    except tomllib.TOMLDecodeError as err:
        raise DataFileError(path, f"not valid TOML: {err}") from err
    if "encoders" not in doc:
        raise DataFileError(path, "no [encoders] section")
    try:
        return parse_section(doc["encoders"])
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from err
