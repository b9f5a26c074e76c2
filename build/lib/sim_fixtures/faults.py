"""A fault schedule for the simulated encoders: what goes wrong, to which node, and when.

Steps name a method of the simulated device (``silence``, ``drop``, ``late``, ``truncate``,
``alarm``, ``reboot``, ``error_frame`` on CAN; ``silence``, ``drop``, ``corrupt``, ``bad_crc``,
``truncate``, ``alarm``, ``exception``, ``port_lost`` on Modbus). ``duration_s`` undoes a
``silence``, ``alarm`` or ``port_lost`` after that long. A TOML file holds ``[[fault]]`` tables::

    format_version = 1
    [[fault]]
    at_s = 5.0
    action = "silence"
    node = 3
    duration_s = 2.0
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from armcal.errors import ConfigError, DataFileError

FORMAT_VERSION = 1


@dataclass(frozen=True)
class FaultStep:
    """At ``at_s`` seconds after the simulator starts, do ``action`` to ``node``."""

    at_s: float
    action: str
    #: CANopen node ID or Modbus address; 0 where the action is not about one node.
    node: int = 0
    #: How many frames ``drop``/``late``/``truncate``/``corrupt``/``bad_crc`` affect.
    count: int = 1
    #: Undo a ``silence``, ``alarm`` or ``port_lost`` after this many seconds.
    duration_s: float | None = None


def load_schedule(path: str | Path, actions: tuple[str, ...]) -> list[FaultStep]:
    """Read ``[[fault]]`` steps; ``actions`` are those the target simulator knows."""
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise DataFileError(path, f"cannot read fault schedule: {err}") from err
    if doc.get("format_version") != FORMAT_VERSION:
        raise DataFileError(path, f"format_version must be {FORMAT_VERSION}")
    steps = []
    for i, table in enumerate(doc.get("fault", []), start=1):
        try:
            step = FaultStep(**table)
        except TypeError as err:
            raise DataFileError(path, f"fault {i}: {err}") from err
        if step.action not in actions:
            raise ConfigError(f"{path}: fault {i}: unknown action {step.action!r}; {actions}")
        steps.append(step)
    return sorted(steps, key=lambda s: s.at_s)
