"""Options and helpers shared by several subcommands."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import sys
from collections.abc import Callable
from typing import Any

from armcal import api
from armcal.base.errors import ConfigError
from armcal.base.escaping import brief
from armcal.calib.posefile import PLAIN_NUMBER
from armcal.calib.profile import ArmProfile, load_profile

#: Seeds are what numpy's generators take from every platform: 0 .. 2**32 - 1.
MAX_SEED = 2**32 - 1

_INTEGER = re.compile(r"[+-]?[0-9]+", re.ASCII)
_LENGTH = re.compile(r"^\s*([A-Za-z0-9_]+)\s*-\s*([A-Za-z0-9_]+)\s*=\s*([0-9.eE+-]+)\s*$")


def integer_in(low: int, high: int) -> Callable[[str], int]:
    """An argparse ``type``: a decimal integer in ``low..high``."""

    def parse(text: str) -> int:
        if not _INTEGER.fullmatch(text.strip()):  # int() also takes 1_0 and other scripts' digits
            raise argparse.ArgumentTypeError(f"{brief(text)} is not an integer")
        if len(text.strip().lstrip("+-").lstrip("0")) > len(str(max(abs(low), abs(high)))):
            raise argparse.ArgumentTypeError(f"{brief(text, quoted=False)} is not in {low}..{high}")
        value = int(text, 10)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is not in {low}..{high}")
        return value

    return parse


def number_in(low: float, high: float, *, zero: bool = False) -> Callable[[str], float]:
    """An argparse ``type``: a finite number in ``(low, high]`` (``[low, high]`` with ``zero``)."""

    def parse(text: str) -> float:
        value = decimal(text)
        above_low = low <= value if zero else low < value
        if not (math.isfinite(value) and above_low and value <= high):
            bounds = f"{'[' if zero else '('}{low:g}, {high:g}]"
            raise argparse.ArgumentTypeError(f"{brief(text, quoted=False)} is not in {bounds}")
        return value

    return parse


def decimal(text: str) -> float:
    """An argparse ``type``: a plain decimal number as a pose file takes it (``nan`` and ``inf``
    pass, for the range check to name): ``float()`` alone also reads ``1_0`` as 10."""
    word = text.strip().lower().lstrip("+-")
    if not (PLAIN_NUMBER.fullmatch(text.strip()) or word in ("nan", "inf", "infinity")):
        raise argparse.ArgumentTypeError(f"{brief(text)} is not a number")
    return float(text)


seed_type = integer_in(0, MAX_SEED)


def file_path(text: str) -> str:
    """An argparse ``type`` for a file option: an empty value (``--out "$UNSET"``) names no file.

    Left through, ``""`` read as "option not given" (``fk --params ""`` computed with the
    nominal arm, ``solve --out ""`` wrote nothing, with exit 0) or as the current folder.
    """
    if not text:
        raise argparse.ArgumentTypeError("an empty path names no file")
    return text


def add_profile_option(parser: argparse._ActionsContainer) -> None:
    parser.add_argument(
        "--profile",
        type=file_path,
        metavar="FILE",
        help="arm profile (TOML); default: the Table 1 arm",
    )


def profile_from(args: argparse.Namespace) -> ArmProfile:
    """The profile ``--profile`` names, with the volume ``--volume`` names (where a command
    has it): the predicted accuracy, the guide's included, is claimed over that volume."""
    profile = load_profile(args.profile)
    volume = getattr(args, "volume", None)
    return profile if volume is None else dataclasses.replace(profile, volume=volume)


#: A tolerance option: finite and positive (``inf`` or ``1e400`` passed any parameter file).
TOLERANCE_MM = number_in(0.0, 100.0)


def add_tolerance_options(parser: argparse.ArgumentParser) -> None:
    """``--tol-point-mm`` and ``--tol-length-mm``: the maximum permissible errors a result is
    judged against (:class:`armcal.api.Tolerances`)."""
    parser.add_argument(
        "--tol-point-mm",
        type=TOLERANCE_MM,
        metavar="MM",
        help="largest deviation per seat from its mean, and predicted worst point error (its "
        f"upper bound), allowed (default: the profile's tol_point_mm, else {api.TOL_POINT_MM})",
    )
    parser.add_argument(
        "--tol-length-mm",
        type=TOLERANCE_MM,
        metavar="MM",
        help="largest length error per bar placement, and predicted worst length error (its "
        f"upper bound), allowed (default {api.TOL_LENGTH_MM})",
    )


def tolerances_from(args: argparse.Namespace, profile: ArmProfile) -> api.Tolerances:
    return api.Tolerances.of(profile, args.tol_point_mm, args.tol_length_mm)


def seat_names(text: str) -> tuple[str, ...]:
    """``--seats A,B``: the seat names, stripped, empty items dropped (checked by the caller)."""
    return tuple(s.strip() for s in text.split(",") if s.strip())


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
    if first == second:
        raise argparse.ArgumentTypeError(f"{text!r}: a length joins two different seats")
    if not 0 < length < math.inf:  # its plausibility: armcal.calib.plausibility
        raise argparse.ArgumentTypeError(f"{text!r}: the length must be finite and above 0 mm")
    return (first, second), length


def lengths_dict(items: list[tuple[tuple[str, str], float]]) -> dict[tuple[str, str], float]:
    out: dict[tuple[str, str], float] = {}
    for pair, length in items:
        if pair in out or pair[::-1] in out:
            raise ConfigError(f"length {pair[0]}-{pair[1]} given twice")
        out[pair] = length
    return out


def bars(items: list[tuple[tuple[str, str], float]]) -> tuple[tuple[str, str, float], ...]:
    """``--length`` options as the simulator places its seats: ``(seat, seat, mm)``."""
    return tuple((a, b, mm) for (a, b), mm in lengths_dict(items).items())


def print_json(obj: object) -> None:
    json.dump(obj, sys.stdout, indent=2)
    sys.stdout.write("\n")


class Renamed(argparse.Action):
    """An option with an old spelling still read: its first option string is the name; any other
    one used stores the same value and prints a deprecation note on stderr."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        name = self.option_strings[0]
        if option_string is not None and option_string != name:
            print(f"armcal: {option_string} is deprecated; use {name}", file=sys.stderr)
        setattr(namespace, self.dest, values)
