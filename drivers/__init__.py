"""Encoder I/O: CANopen CiA 406 over python-can, Modbus RTU over pyserial. Knows no calibration.

Backends are found by name in :data:`BACKENDS` and imported only when used, so importing
``drivers`` does not import python-can or pyserial::

    from armcal.drivers import open_source
    with open_source("can", interface="socketcan", channel="can0") as source:
        sample = source.read(timeout_s=0.5)
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from armcal.drivers.base import EncoderSource, EncoderStatus, FaultEvent, Sample
from armcal.drivers.config import load_config
from armcal.drivers.errors import DriverInitError

# backend name => (module, class name)
BACKENDS: dict[str, tuple[str, str]] = {
    "can": ("armcal.drivers.can_source", "CanEncoderSource"),
    "serial": ("armcal.drivers.serial_source", "ModbusEncoderSource"),
}

__all__ = [
    "BACKENDS",
    "EncoderSource",
    "EncoderStatus",
    "FaultEvent",
    "Sample",
    "open_config",
    "open_source",
    "source_class",
]


def source_class(backend: str) -> type[EncoderSource]:
    """The source class registered as ``backend``, imported now.

    :raises DriverInitError: unknown name (the message lists the valid ones) or failed import.
    """
    if backend not in BACKENDS:
        raise DriverInitError(
            f"unknown encoder backend {backend!r}; valid: {', '.join(sorted(BACKENDS))}"
        )
    module_name, class_name = BACKENDS[backend]
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise DriverInitError(
            f"encoder backend {backend!r} needs {err.name!r}, which is not installed"
        ) from None
    return getattr(module, class_name)


def open_source(backend: str, **kwargs: Any) -> EncoderSource:
    """Construct and open the ``backend`` source with plain keyword arguments."""
    return source_class(backend)(**kwargs).open()


def open_config(path: str | Path, **overrides: Any) -> EncoderSource:
    """Open the source described by the ``[encoders]`` section of a TOML file."""
    backend, kwargs = load_config(path)
    return open_source(backend, **{**kwargs, **overrides})
