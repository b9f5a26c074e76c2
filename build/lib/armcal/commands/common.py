"""Options and helpers shared by several subcommands."""

from __future__ import annotations

import argparse
import json
import re
import sys

from armcal.errors import ConfigError
from calib.profile import ArmProfile, load_profile

_LENGTH = re.compile(r"^\s*([A-Za-z0-9_]+)\s*-\s*([A-Za-z0-9_]+)\s*=\s*([0-9.eE+-]+)\s*$")


def add_profile_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--profile", metavar="FILE", help="arm profile (TOML); default: the Table 1 arm"
    )


def profile_from(args: argparse.Namespace) -> ArmProfile:
    return load_profile(args.profile)


def add_length_option(parser: argparse.ArgumentParser, help_text: str) -> None:
    parser.add_argument(
        "--length",
        metavar="A-B=MM",
        action="append",
        default=[],
        type=parse_length,
        help=help_text,
    )


def parse_length(text: str) -> tuple[tuple[str, str], float]:
    """``"A-B=300.000"`` -> ``(("A", "B"), 300.0)``: seats A and B are 300 mm apart."""
    match = _LENGTH.match(text)
    if not match:
        raise argparse.ArgumentTypeError(f"{text!r} is not SEAT-SEAT=MM (e.g. A-B=300.000)")
    first, second, value = match.groups()
    try:
        length = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a length in mm") from None
    if first == second or not length > 0:
        raise argparse.ArgumentTypeError(f"{text!r}: two different seats and a positive length")
    return (first, second), length


def lengths_dict(items: list[tuple[tuple[str, str], float]]) -> dict[tuple[str, str], float]:
    out: dict[tuple[str, str], float] = {}
    for pair, length in items:
        if pair in out or pair[::-1] in out:
            raise ConfigError(f"length {pair[0]}-{pair[1]} given twice")
        out[pair] = length
    return out


def print_json(obj: object) -> None:
    json.dump(obj, sys.stdout, indent=2)
    sys.stdout.write("\n")
