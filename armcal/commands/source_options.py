"""The encoder-source options shared by every command that reads the arm's encoders."""

from __future__ import annotations

import argparse
from typing import Any

from armcal.base.errors import ConfigError
from armcal.commands.common import file_path, integer_in, number_in
from armcal.drivers.config import (
    MAX_COUNTS_PER_REV,
    RESPONSE_TIMEOUT_S,
    check_options,
    load_config,
    python_can_settings,
)


def add_source_options(parser: argparse.ArgumentParser, *, required: bool = True) -> None:
    """``--config FILE`` or ``--transport can|serial`` with its connection options."""
    source = parser.add_mutually_exclusive_group(required=required)
    source.add_argument(
        "--config", type=file_path, metavar="FILE", help="TOML file with an [encoders] section"
    )
    source.add_argument("--transport", choices=("can", "serial"), help="connect without a file")
    parser.add_argument(
        "--interface",
        help="python-can interface (CAN); default: python-can's configuration (can.rc, "
        "CAN_INTERFACE, ~/.canrc ...), else socketcan",
    )
    parser.add_argument(
        "--channel", help="python-can channel (CAN); default as for --interface, else can0"
    )
    parser.add_argument("--port", help="serial device, pty or pyserial URL (serial)")
    parser.add_argument(
        "--baudrate", type=integer_in(50, 10_000_000), default=115200, help="serial line speed"
    )
    parser.add_argument(
        "--parity", choices=("E", "N", "O"), default="E", help="serial parity (a pty needs N)"
    )
    parser.add_argument(
        "--response-timeout-s",
        type=number_in(0.0, 10.0),
        metavar="S",
        help="serial: wait this long for an encoder's answer before calling it silent "
        f"(default {RESPONSE_TIMEOUT_S:g})",
    )
    parser.add_argument(
        "--counts-per-rev",
        type=integer_in(2, MAX_COUNTS_PER_REV),
        help="encoder resolution; CAN default: read 0x6001 by SDO",
    )


def source_config(args: argparse.Namespace) -> tuple[str, dict[str, Any]]:
    """``(backend, kwargs)`` for :func:`armcal.drivers.open_source` from the parsed options;
    ``args.source_origin`` says where the CAN settings came from.

    :raises ConfigError: serial without ``--port`` and ``--counts-per-rev``, no source, or a
        value out of its range (:func:`armcal.drivers.config.check_options`, as for a file).
    :raises DataFileError: the ``--config`` file cannot be read.
    """
    if args.config:
        args.source_origin = f"from {args.config}"
        return load_config(args.config)
    kwargs: dict[str, Any] = {}
    if args.counts_per_rev is not None:
        kwargs["counts_per_rev"] = args.counts_per_rev
    if args.transport == "can":
        can_settings, args.source_origin = python_can_settings(args.interface, args.channel)
        kwargs |= can_settings
    elif args.transport != "serial":
        raise ConfigError("give --config FILE or --transport can|serial")
    elif not args.port or args.counts_per_rev is None:
        raise ConfigError("--transport serial needs --port and --counts-per-rev")
    else:
        kwargs |= {"port": args.port, "baudrate": args.baudrate, "parity": args.parity}
        if args.response_timeout_s is not None:
            kwargs["response_timeout_s"] = args.response_timeout_s
    check_options(args.transport, kwargs)
    return args.transport, kwargs
