"""The ``[encoders]`` TOML section and the per-joint settings, parsed and validated here only.

Constructors of the backends call :func:`joint_scaling` and :func:`joint_ids` on their keyword
arguments, and :func:`load_config` turns a TOML file into ``(backend, kwargs)`` for
:func:`armcal.drivers.open_source`, so a file and a Python call are checked by the same code.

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

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from armcal.base.errors import ConfigError, DataFileError
from armcal.base.inputfiles import read_toml
from armcal.drivers.base import N_JOINTS, JointScaling

TRANSPORTS = ("can", "serial")
#: Seconds a Modbus encoder is given to answer before it is called silent (the serial
#: driver's default): a real encoder at 115200 baud answers within a few milliseconds.
RESPONSE_TIMEOUT_S = 0.05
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


#: The serial keys that describe the line and the registers (what a Modbus scan needs).
MODBUS_LINE_KEYS = _SERIAL_KEYS - {"addresses", "alarm_mask", "warning_mask"}


def bus_options(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The python-can ``Bus()`` arguments among a CAN source's keyword arguments."""
    return {k: v for k, v in kwargs.items() if k not in _CAN_KEYS | _COMMON_KEYS}


#: armcal's CAN interface and channel when neither the command line nor python-can's own
#: configuration names one.
DEFAULT_CAN = {"interface": "socketcan", "channel": "can0"}


def python_can_settings(
    interface: str | None = None, channel: str | None = None
) -> tuple[dict[str, Any], str]:
    """Interface and channel (and a bit rate) for a command line that gave none or one of them:
    python-can's own conventions, in python-can's order (``can.rc``, the environment
    ``CAN_INTERFACE`` / ``CAN_CHANNEL`` / ``CAN_BITRATE`` / ``CAN_CONFIG``, the first of its
    configuration files such as ``~/.canrc``), then armcal's ``socketcan can0``. Returns the
    settings and where each came from, for the command to say.
    """
    import can

    sources: list[tuple[str, Mapping[str, Any]]] = [
        ("the command line", {"interface": interface, "channel": channel}),
        ("can.rc", can.rc),
        (
            "the environment (CAN_INTERFACE ...)",
            can.util.load_environment_config(),
        ),
    ]
    for name in can.util.CONFIG_FILES:
        path = Path(name).expanduser()
        if path.is_file():
            sources.append((str(path), can.util.load_file_config(path)))
    sources.append(("armcal's default", DEFAULT_CAN))
    settings: dict[str, Any] = {}
    origins: dict[str, list[str]] = {}
    for origin, config in sources:
        for key in ("interface", "channel", "bitrate"):
            if key not in settings and config.get(key) not in (None, ""):
                settings[key] = config[key]
                origins.setdefault(origin, []).append(key)
    if "bitrate" in settings:
        try:
            settings["bitrate"] = int(settings["bitrate"])
        except ValueError:
            raise ConfigError(f"bitrate must be an integer, got {settings['bitrate']!r}") from None
    told = "; ".join(f"{', '.join(keys)} from {origin}" for origin, keys in origins.items())
    return settings, told


#: Most counts per revolution an encoder reports (32-bit positions).
MAX_COUNTS_PER_REV = 1 << 32


def _per_joint(name: str, value: Any, kind: type) -> tuple:
    values = list(value) if isinstance(value, Sequence) and not isinstance(value, str) else None
    if values is None:
        values = [value] * N_JOINTS
    if len(values) != N_JOINTS:
        raise ConfigError(f"{name} needs one value or {N_JOINTS}, got {len(values)}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigError(f"{name} values must be finite numbers, got {v!r}")
        if not isinstance(v, kind | int):
            raise ConfigError(f"{name} values must be integers, got {v!r}")
    return tuple(kind(v) for v in values)


def joint_scaling(
    counts_per_rev: int | Sequence[int],
    direction: int | Sequence[int] = 1,
    offset_deg: float | Sequence[float] = 0.0,
) -> JointScaling:
    """Validate the counts-to-degrees settings (one value for all joints, or six)."""
    cpr = _per_joint("counts_per_rev", counts_per_rev, int)
    if any(not 2 <= c <= MAX_COUNTS_PER_REV for c in cpr):
        raise ConfigError(f"counts_per_rev must be in 2..2**32, got {cpr}")
    sign = _per_joint("direction", direction, int)
    if any(s not in (1, -1) for s in sign):
        raise ConfigError(f"direction must be +1 or -1 per joint, got {sign}")
    offset = _per_joint("offset_deg", offset_deg, float)
    if any(abs(o) > 360.0 for o in offset):
        raise ConfigError(f"offset_deg must be within -360..360 degrees, got {offset}")
    return JointScaling(cpr, sign, offset)


def joint_ids(name: str, ids: Sequence[int], low: int, high: int) -> tuple[int, ...]:
    """Six distinct node IDs or addresses in ``low..high``."""
    if isinstance(ids, str) or not isinstance(ids, Sequence | range):
        raise ConfigError(f"{name} needs {N_JOINTS} integers in {low}..{high}, got {ids!r}")
    ids = tuple(ids)
    if any(isinstance(i, bool) or not isinstance(i, int) or not low <= i <= high for i in ids):
        raise ConfigError(f"{name} must be integers in {low}..{high}, got {list(ids)}")
    if len(ids) != N_JOINTS or len(set(ids)) != N_JOINTS:
        raise ConfigError(f"{name} needs {N_JOINTS} distinct values, got {list(ids)}")
    return ids


def positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < math.inf:
        raise ConfigError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def _number_in(low: float, high: float, *, integer: bool = False) -> Callable[[str, Any], None]:
    kind = "an integer" if integer else "a number"

    def check(name: str, value: Any) -> None:
        types = int if integer else int | float
        if isinstance(value, bool) or not isinstance(value, types) or not low <= value <= high:
            raise ConfigError(f"{name} must be {kind} in {low:g}..{high:g}, got {value!r}")

    return check


def _of_type(kind: type | tuple[type, ...], what: str) -> Callable[[str, Any], None]:
    def check(name: str, value: Any) -> None:
        if isinstance(value, bool) != (kind is bool) or not isinstance(value, kind):
            raise ConfigError(f"{name} must be {what}, got {value!r}")
        if isinstance(value, str) and not value:
            raise ConfigError(f"{name} must not be empty")

    return check


def _seconds(high_s: float, *, zero_disables: bool = False) -> Callable[[str, Any], None]:
    def check(name: str, value: Any) -> None:
        if zero_disables and value == 0 and not isinstance(value, bool):
            return
        if value is not None and positive(name, value) > high_s:
            raise ConfigError(f"{name} must be at most {high_s:g} s, got {value!r}")

    return check


def _status_offset(name: str, value: Any) -> None:
    if value is not None:
        _number_in(1, MODBUS_MAX_READ - 1, integer=True)(name, value)


#: Most registers one Modbus "read holding registers" request returns.
MODBUS_MAX_READ = 125

#: The type and range of every key a source takes (ranges: what real encoders can use).
_CHECKS: dict[str, Callable[[str, Any], object]] = {
    "interface": _of_type(str, "a python-can interface name"),
    "channel": _of_type((str, int), "a channel name or number"),
    "node_ids": lambda name, v: joint_ids(name, v, 1, 127),
    "sync_rate_hz": _number_in(0.1, 1000.0),
    "sync_counter_overflow": _number_in(0, 240, integer=True),
    "sync_window_s": _seconds(10.0),
    "heartbeat_timeout_s": _seconds(60.0, zero_disables=True),
    "sdo_timeout_s": _seconds(10.0),
    "start_nodes": _of_type(bool, "true or false"),
    "port": _of_type(str, "a device, pty or pyserial URL"),
    "baudrate": _number_in(50, 10_000_000, integer=True),
    "parity": _of_type(str, '"N", "E" or "O"'),
    "stopbits": _number_in(1, 2, integer=True),
    "addresses": lambda name, v: joint_ids(name, v, 1, 247),
    "register": _number_in(0, 65535, integer=True),
    "width_bits": _number_in(16, 32, integer=True),
    "status_offset": _status_offset,
    "alarm_mask": _number_in(0, 0xFFFF, integer=True),
    "warning_mask": _number_in(0, 0xFFFF, integer=True),
    "response_timeout_s": _seconds(10.0),
}


def check_options(transport: str, kwargs: Mapping[str, Any]) -> None:
    """Type and range of every ``(backend, kwargs)`` option, before a source is built.

    The constructors check what they interpret (parity, word order, width); this adds what
    they would pass on or misread (``baudrate = 1.5`` became 1 baud, ``counts_per_rev = 0``
    silently 2, ``status_offset = 200`` beyond one request).

    :raises ConfigError: naming the key and the range.
    """
    if transport == "serial" and "port" not in kwargs:
        raise ConfigError("serial needs a port (a device, pty or pyserial URL)")
    if transport == "serial" and "counts_per_rev" not in kwargs:
        raise ConfigError("serial needs counts_per_rev (it cannot be read from the encoder)")
    joint_scaling(
        kwargs.get("counts_per_rev", 2), kwargs.get("direction", 1), kwargs.get("offset_deg", 0.0)
    )
    for key, value in kwargs.items():
        if key in _CHECKS:
            _CHECKS[key](key, value)
    if transport == "serial":
        words = 2 if kwargs.get("width_bits", 32) == 32 else 1
        last = max(words, (kwargs.get("status_offset") or 0) + 1)
        if kwargs.get("register", 0) + last - 1 > 65535:
            raise ConfigError("register + the registers read run past 65535")


def parse_section(section: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """``[encoders]`` as a dict -> ``(backend, kwargs)``; unknown keys and bad values refused."""
    if not isinstance(section, dict):
        raise ConfigError(f"[encoders] must be a table, got {section!r}")
    unknown = set(section) - _COMMON_KEYS - set(TRANSPORTS)
    if unknown:
        raise ConfigError(f"unknown key(s) in [encoders]: {', '.join(sorted(unknown))}")
    transport = section.get("transport")
    if transport not in TRANSPORTS:
        raise ConfigError(f"[encoders] transport must be one of {TRANSPORTS}, got {transport!r}")
    sub = _table(section.get(transport, {}), f"[encoders.{transport}]")
    allowed = _CAN_KEYS if transport == "can" else _SERIAL_KEYS
    unknown = set(sub) - allowed
    if unknown:
        raise ConfigError(f"unknown key(s) in [encoders.{transport}]: {', '.join(sorted(unknown))}")
    kwargs: dict[str, Any] = {
        k: section[k] for k in ("counts_per_rev", "direction", "offset_deg") if k in section
    }
    bus_options = _table(sub.pop("bus", {}), "[encoders.can.bus]")
    kwargs.update(sub)
    check_options(transport, kwargs)
    kwargs.update(bus_options)
    return transport, kwargs


def section_of(transport: str, kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[encoders]`` section that :func:`parse_section` reads back as ``(transport,
    kwargs)``: what ``armcal encoders --scan --write-config`` writes.

    :raises ConfigError: a value :func:`parse_section` would refuse.
    """
    allowed = _CAN_KEYS if transport == "can" else _SERIAL_KEYS
    section: dict[str, Any] = {"transport": transport}
    sub: dict[str, Any] = {}
    bus: dict[str, Any] = {}
    for key, value in kwargs.items():
        if key in _COMMON_KEYS:
            section[key] = _plain(value)
        else:
            (sub if key in allowed else bus)[key] = _plain(value)
    if bus and transport != "can":
        raise ConfigError(f"unknown key(s) for serial: {', '.join(sorted(bus))}")
    if bus:
        sub["bus"] = bus
    section[transport] = sub
    if parse_section(section) != (transport, {k: _plain(v) for k, v in kwargs.items()}):
        raise ConfigError(f"these settings do not survive a round trip: {dict(kwargs)}")
    return section


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _table(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"{where} must be a table, got {value!r}")
    return dict(value)


def load_config(path: str | Path) -> tuple[str, dict[str, Any]]:
    """Read the ``[encoders]`` section of a TOML file.

    :raises DataFileError: the file is missing or not TOML, or has no ``[encoders]`` section.
    :raises ConfigError: a key is unknown or a value invalid.
    """
    doc = read_toml(path)
    if "encoders" not in doc:
        raise DataFileError(path, "no [encoders] section")
    try:
        return parse_section(doc["encoders"])
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from err
