"""A fault schedule for the simulated encoders: what goes wrong, to which node, and when.

Steps name a method of the simulated device (``silence``, ``drop``, ``late``, ``truncate``,
``alarm``, ``reboot``, ``error_frame``, ``adapter_lost`` (the appliance's adapter pulled for
``duration_s``, default 3 s; armcal_sim bus only) on CAN; ``silence``, ``drop``, ``corrupt``,
``bad_crc``, ``truncate``, ``alarm``, ``exception``, ``port_lost`` on Modbus). ``duration_s``
undoes a ``silence``, ``alarm`` or ``port_lost`` after that long. A TOML file holds
``[[fault]]`` tables::

    format_version = 1
    [[fault]]
    at_s = 5.0
    action = "silence"
    node = 3
    duration_s = 2.0
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from armcal.base.errors import ConfigError, DataFileError
from armcal.base.inputfiles import read_toml

FORMAT_VERSION = 1
#: The simulators' default node IDs (CAN) and addresses (Modbus).
DEFAULT_NODES = (1, 2, 3, 4, 5, 6)
#: Actions about the bus or the line, not one node: ``node`` is 0 (``error_frame``: 1 = bus-off).
NODELESS = {"error_frame": (0, 1), "shuffle": (0,), "port_lost": (0,), "adapter_lost": (0,)}
#: Latest step and longest duration a schedule may name (s), most frames a step may affect.
MAX_TIME_S = 1e6
MAX_COUNT = 1_000_000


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


def check_step(
    step: FaultStep, actions: Collection[str], nodes: Collection[int] = DEFAULT_NODES
) -> None:
    """Refuse a step the simulator cannot carry out (it would kill its thread or hang a run).

    :raises ConfigError: naming the field and what it may be.
    """
    if step.action not in actions:
        raise ConfigError(f"unknown action {step.action!r}; valid: {', '.join(actions)}")
    if not _is_number(step.at_s) or not 0 <= step.at_s <= MAX_TIME_S:
        raise ConfigError(f"at_s must be seconds in 0..{MAX_TIME_S:g}, got {step.at_s!r}")
    allowed = NODELESS.get(step.action, tuple(nodes))
    if not _is_int(step.node) or step.node not in allowed:
        raise ConfigError(
            f"node {step.node!r} for {step.action!r}: the simulator has {list(allowed)}"
        )
    if not _is_int(step.count) or not 1 <= step.count <= MAX_COUNT:
        raise ConfigError(f"count must be an integer in 1..{MAX_COUNT}, got {step.count!r}")
    if step.duration_s is not None and not (
        _is_number(step.duration_s) and 0 < step.duration_s <= MAX_TIME_S
    ):
        raise ConfigError(
            f"duration_s must be seconds in (0, {MAX_TIME_S:g}], got {step.duration_s!r}"
        )


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


def _is_int(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int)


def load_schedule(
    path: str | Path, actions: Collection[str], nodes: Collection[int] = DEFAULT_NODES
) -> list[FaultStep]:
    """Read ``[[fault]]`` steps; ``actions`` and ``nodes`` are those the target simulator has.

    :raises DataFileError: unreadable, not TOML, another format version, or ``fault`` not a
        list of tables.
    :raises ConfigError: a step the simulator cannot carry out (:func:`check_step`).
    """
    doc = read_toml(path)
    if doc.get("format_version") != FORMAT_VERSION:
        raise DataFileError(path, f"format_version must be {FORMAT_VERSION}")
    tables = doc.get("fault", [])
    if not isinstance(tables, list) or not all(isinstance(t, Mapping) for t in tables):
        raise DataFileError(path, "fault must be [[fault]] tables")
    names = {f.name for f in fields(FaultStep)}
    steps = []
    for i, table in enumerate(tables, start=1):
        unknown = sorted(set(table) - names)
        if unknown or "at_s" not in table or "action" not in table:
            raise DataFileError(
                path, f"fault {i}: needs at_s and action; unknown key(s): {', '.join(unknown)}"
            )
        step = FaultStep(**table)
        try:
            check_step(step, actions, nodes)
        except ConfigError as err:
            raise ConfigError(f"{path}: fault {i}: {err}") from err
        steps.append(step)
    return sorted(steps, key=lambda s: s.at_s)
