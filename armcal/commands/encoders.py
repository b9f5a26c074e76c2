"""``armcal encoders``: live joint angles and encoder status, the first check of a wired arm."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from typing import Any

from armcal.commands.common import number_in
from armcal.commands.source_options import add_source_options, source_config
from armcal.drivers import EncoderSource, Sample, open_source
from armcal.drivers.base import LOST
from armcal.drivers.errors import DriverError

#: Seconds a read may wait before the display reports the fault and tries again.
READ_TIMEOUT_S = 1.0


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = "Connect to the arm's six encoders and show angles, status and faults."
    add_source_options(parser)
    parser.add_argument("--once", action="store_true", help="print one sample and exit")
    parser.add_argument("--json", action="store_true", help="one JSON object per sample")
    parser.add_argument(
        "--refresh-hz",
        type=number_in(0.0, 1000.0),
        default=10.0,
        help="display rate of the live view, 0 to 1000 Hz",
    )
    parser.set_defaults(func=run)


def _open(args: argparse.Namespace) -> EncoderSource:
    backend, kwargs = source_config(args)
    return open_source(backend, **kwargs)


def sample_dict(sample: Sample, source: EncoderSource) -> dict[str, Any]:
    """A sample as JSON-ready data, with the source's fault counts so far."""
    return {
        "timestamp_s": sample.timestamp_s,
        "angles_deg": [round(float(a), 6) for a in sample.angles_deg],
        "counts": list(sample.counts),
        "status": [s.name or "OK" for s in sample.status],
        "sync_counter": sample.sync_counter,
        "poll_start_s": sample.poll_start_s,
        "poll_end_s": sample.poll_end_s,
        "events": [dataclasses.asdict(e) for e in sample.events],
        "fault_counts": dict(source.fault_counts),
    }


def sample_line(sample: Sample, source: EncoderSource) -> str:
    angles = "  ".join(f"J{j}={a:9.4f}" for j, a in enumerate(sample.angles_deg, start=1))
    flagged = [
        f"J{j}:{s.name}" for j, s in enumerate(sample.status, start=1) if s.name not in (None, "OK")
    ]
    faults = sum(source.fault_counts.values())
    return f"{angles}  deg  {' '.join(flagged) or 'all OK'}  faults={faults}"


def _show(sample: Sample, source: EncoderSource, as_json: bool) -> None:
    if as_json:
        print(json.dumps(sample_dict(sample, source)), flush=True)
        return
    for event in sample.events:  # an incident's start, and its end
        if event.kind == LOST and event.end_s is not None:
            print(event.message, flush=True)  # "bus back after ..."
            continue
        over = "" if event.end_s is None else f" (over after {event.end_s - event.start_s:.2f} s)"
        print(f"fault{over}: {event.message}", flush=True)
    print(sample_line(sample, source), flush=True)


def run(args: argparse.Namespace) -> int:
    with _open(args) as source:
        if args.once:
            _show(source.read(READ_TIMEOUT_S), source, args.json)
            return 0
        period_s = 1.0 / args.refresh_hz
        next_s = 0.0
        failing = 0  # the incident of the failing reads, printed once
        try:
            while True:
                try:
                    sample = source.read(READ_TIMEOUT_S)
                except DriverError as err:
                    incident = source.record_fault(err).incident  # the one read recorded
                    if incident != failing:
                        failing = incident
                        print(f"fault: {err}", file=sys.stderr, flush=True)
                    continue
                failing = 0
                if time.monotonic() >= next_s or sample.events:
                    next_s = time.monotonic() + period_s
                    _show(sample, source, args.json)
        except KeyboardInterrupt:
            return 0
