"""``armcal encoders``: live joint angles and encoder status, the first check of a wired arm;
``--scan`` finds the encoders on a bus and ``--commission`` configures CANopen ones for armcal."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from typing import TYPE_CHECKING, Any

import tomli_w

from armcal.acquisition.reader import DEFAULT_ANSWER_TIMEOUT_S, ReopeningReader
from armcal.base import exit_status
from armcal.base.atomicfile import atomic_write_bytes, check_output
from armcal.base.errors import ConfigError, NoAnswerError
from armcal.commands.common import integer_in, number_in, print_json
from armcal.commands.source_options import add_source_options, source_config
from armcal.drivers import Sample, open_source
from armcal.drivers.base import LOST, N_JOINTS
from armcal.drivers.config import MODBUS_LINE_KEYS, bus_options, section_of
from armcal.drivers.errors import DriverError
from armcal.drivers.scan import CanNode, CanScan, ModbusScan, transmission_type_text

if TYPE_CHECKING:
    from armcal.commands.job_events import JobEvents

#: Seconds a read may wait before the display reports the fault and tries again.
READ_TIMEOUT_S = 1.0


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = "Connect to the arm's six encoders and show angles, status and faults."
    add_source_options(parser)
    parser.add_argument("--once", action="store_true", help="print one sample and exit")
    parser.add_argument(
        "--answer-timeout-s",
        type=number_in(0.0, 3600.0),
        default=DEFAULT_ANSWER_TIMEOUT_S,
        metavar="S",
        help="encoders with no good sample this long after opening never answered: exit 3 "
        f"(default {DEFAULT_ANSWER_TIMEOUT_S:g})",
    )
    parser.add_argument("--json", action="store_true", help="one JSON object per sample")
    parser.add_argument(
        "--refresh-hz",
        type=number_in(0.0, 1000.0),
        default=10.0,
        help="display rate of the live view, 0 to 1000 Hz",
    )
    task = parser.add_mutually_exclusive_group()
    task.add_argument(
        "--scan",
        action="store_true",
        help="find the encoders: CAN node IDs 1..127 or Modbus addresses 1..247, what each is "
        "and whether it suits armcal",
    )
    task.add_argument(
        "--commission",
        action="store_true",
        help="CAN: write TPDO1 (position on every SYNC) and the heartbeat, store, read back",
    )
    task.add_argument(
        "--set-node-id",
        type=integer_in(1, 127),
        metavar="ID",
        help="CAN: give the one encoder alone on the bus this node-ID by LSS (CiA 305), stored",
    )
    parser.add_argument(
        "--write-config",
        metavar="FILE",
        help="with --scan: write an [encoders] section for the six encoders found",
    )
    parser.add_argument(
        "--joints",
        type=id_list,
        metavar="IDS",
        help="node IDs or addresses of joints 1..6 in order, e.g. 3,7,12,20,21,22 (--scan "
        "--write-config: default ascending; --commission: the nodes to commission)",
    )
    parser.add_argument(
        "--heartbeat-ms",
        type=integer_in(1, 65535),
        default=1000,
        help="--commission: heartbeat producer time 0x1017 (ms)",
    )
    parser.add_argument(
        "--yes", action="store_true", help="--commission, --set-node-id: do not ask"
    )
    parser.set_defaults(func=run)


def id_list(text: str) -> list[int]:
    """``3,7,12,20,21,22`` -> six distinct IDs."""
    try:
        ids = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of integers: {text!r}") from None
    if len(ids) != N_JOINTS or len(set(ids)) != N_JOINTS or not all(1 <= i <= 247 for i in ids):
        raise argparse.ArgumentTypeError(f"give six distinct IDs 1..247, got {text!r}")
    return ids


def _say_bus(backend: str, kwargs: dict[str, Any], args: argparse.Namespace) -> None:
    """Which CAN interface and channel are used, and where they came from (stderr)."""
    if backend == "can":
        where = f"{kwargs['interface']} {kwargs['channel']}"
        print(f"CAN: {where} ({args.source_origin})", file=sys.stderr, flush=True)


# --- scan -----------------------------------------------------------------------------------


def _scan(args: argparse.Namespace) -> int:
    from armcal.drivers.scan import scan_can, scan_modbus

    backend, kwargs = source_config(args)
    _say_bus(backend, kwargs, args)
    if args.write_config:
        check_output(args.write_config)  # refused before the bus is touched
    scan: CanScan | ModbusScan
    if backend == "can":
        scan = scan_can(kwargs["interface"], kwargs["channel"], **bus_options(kwargs))
        found = [n.node for n in scan.suitable]
    else:
        scan = scan_modbus(**{k: v for k, v in kwargs.items() if k in MODBUS_LINE_KEYS})
        found = [d.address for d in scan.suitable]
    if args.json:
        print_json(scan.to_dict())
    else:
        print(scan_text(scan))
    if args.write_config:
        ids = _joint_ids(args.joints, found, "node" if backend == "can" else "address")
        key = "node_ids" if backend == "can" else "addresses"
        section = section_of(backend, {**kwargs, key: ids})
        atomic_write_bytes(args.write_config, tomli_w.dumps({"encoders": section}).encode())
        print(
            f"wrote {args.write_config}: joints 1..6 = {', '.join(map(str, ids))}",
            file=sys.stderr if args.json else sys.stdout,
        )
    if not (scan.nodes if isinstance(scan, CanScan) else scan.devices):
        return exit_status.NO_HARDWARE
    return exit_status.DONE


def _joint_ids(joints: list[int] | None, suitable: list[int], what: str) -> list[int]:
    """Joints 1..6: ``--joints`` (each must be suitable) or the six suitable in ascending order."""
    if joints is None:
        if len(suitable) != N_JOINTS:
            raise ConfigError(
                f"{len(suitable)} suitable {what}s, not {N_JOINTS}: nothing written "
                "(choose six with --joints, or fix what the scan names)"
            )
        return sorted(suitable)
    unsuitable = [i for i in joints if i not in suitable]
    if unsuitable:
        raise ConfigError(
            f"--joints: {', '.join(map(str, unsuitable))} not among the suitable {what}s found "
            f"({', '.join(map(str, suitable)) or 'none'}): nothing written"
        )
    return joints


def _hex(value: int | None, digits: int = 8) -> str:
    return "?" if value is None else f"0x{value:0{digits}X}"


def scan_text(scan: CanScan | ModbusScan) -> str:
    """The scan as a technician reads it: one block per node, then gaps and what is wrong."""
    lines = []
    if isinstance(scan, CanScan):
        lines.append(
            f"scan of {scan.interface} {scan.channel}: {len(scan.nodes)} node(s) "
            f"answered in {scan.elapsed_s:.1f} s"
        )
        for n in scan.nodes:
            lines.append(
                f"node {n.node:3d}  vendor {_hex(n.vendor)} product {_hex(n.product)} "
                f"revision {_hex(n.revision)} serial {n.identity_serial}  "
                f"device type {_hex(n.device_type)}"
            )
            mapped = ", ".join(_hex(m) for m in n.tpdo1_mapping) or "nothing"
            kind = n.tpdo1_type
            kind_text = "?" if kind is None else f"{kind} ({transmission_type_text(kind)})"
            lines.append(
                f"          resolution {n.resolution} counts/rev, serial number 0x650B "
                f"{n.serial_number}, heartbeat {n.heartbeat_ms} ms, "
                f"{n.nmt_state or 'no heartbeat heard'}"
            )
            lines.append(
                f"          TPDO1 COB-ID {_hex(n.tpdo1_cob_id)}, type {kind_text}, maps {mapped}"
            )
            lines.append(
                "          suits armcal"
                if n.suitable
                else "          does not suit armcal: " + "; ".join(n.problems)
            )
        for node, state in scan.heard_only.items():
            lines.append(f"node {node:3d}  heard ({state}) but did not answer SDO")
        unsuited = [n for n in scan.nodes if not n.suitable and "TPDO1" in " ".join(n.problems)]
        if unsuited:
            lines.append("armcal encoders --commission sets TPDO1 and heartbeat of CiA 406 nodes")
    else:
        lines.append(
            f"scan of {scan.port} at {scan.baudrate} baud, parity {scan.parity}: "
            f"{len(scan.devices)} address(es) answered in {scan.elapsed_s:.1f} s"
        )
        for d in scan.devices:
            if d.suitable:
                status = "" if d.status is None else f", status 0x{d.status:04X}"
                lines.append(f"address {d.address:3d}  position {d.position} counts{status}")
            else:
                lines.append(
                    f"address {d.address:3d}  answered Modbus exception 0x{d.exception:02X}"
                    " to the position registers: check register and width"
                )
    if scan.gaps:
        lines.append(f"gaps: no answer from {_ranges(scan.gaps)}")
    lines += scan.verdict() or [f"six suitable: {', '.join(str(i) for i in _ids(scan))}"]
    return "\n".join(lines)


def _ids(scan: CanScan | ModbusScan) -> list[int]:
    if isinstance(scan, CanScan):
        return [n.node for n in scan.suitable]
    return [d.address for d in scan.suitable]


def _ranges(ids: list[int]) -> str:
    """``[4, 5, 6, 8]`` -> ``4-6, 8``."""
    runs: list[list[int]] = []
    for i in ids:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(str(r[0]) if len(r) == 1 else f"{r[0]}-{r[-1]}" for r in runs)


# --- commission -------------------------------------------------------------------------------


def _commission(args: argparse.Namespace) -> int:
    from armcal.drivers.can_source import open_bus
    from armcal.drivers.commission import commission
    from armcal.drivers.scan import scan_can

    backend, kwargs = source_config(args)
    _say_bus(backend, kwargs, args)
    if backend != "can":
        raise ConfigError("--commission is for CANopen encoders (--transport can)")
    scan = scan_can(kwargs["interface"], kwargs["channel"], **bus_options(kwargs))
    encoders = [n for n in scan.nodes if n.device_type and n.device_type & 0xFFFF == 406]
    if args.joints:
        targets = args.joints
    elif args.config:
        targets = list(kwargs.get("node_ids", ()))
    else:
        targets = [n.node for n in encoders]
    by_id = {n.node: n for n in scan.nodes}
    missing = [t for t in targets if t not in by_id]
    if not targets or missing:
        print(scan_text(scan), file=sys.stderr)
        what = (
            f"node(s) {', '.join(map(str, missing))} did not answer"
            if missing
            else "no CiA 406 node found"
        )
        print(f"nothing to commission: {what}; nothing written", file=sys.stderr)
        return exit_status.NO_HARDWARE
    print(commission_plan([by_id[t] for t in targets], args.heartbeat_ms))
    if not args.yes and not _confirmed(f"commission {len(targets)} node(s)?"):
        print("not confirmed: nothing written", file=sys.stderr)
        return exit_status.BAD_INPUT
    bus = open_bus(kwargs["interface"], kwargs["channel"], **bus_options(kwargs))
    try:
        results = commission(bus, targets, heartbeat_ms=args.heartbeat_ms)
    finally:
        bus.shutdown()
    if args.json:
        print_json({"nodes": [r.to_dict() for r in results]})
    for r in results:
        if r.ok:
            line = f"node {r.node}: commissioned and stored; read back " + ", ".join(
                f"{k} = {_hex(v)}" for k, v in r.read_back.items()
            )
        elif r.failed:
            line = f"node {r.node}: REFUSED {r.failed}; steps done: {', '.join(r.done) or 'none'}"
        else:
            line = f"node {r.node}: read back differs at {', '.join(r.mismatched)}: " + ", ".join(
                f"{k} = {_hex(v)}" for k, v in r.read_back.items()
            )
        print(line, file=sys.stderr if args.json else sys.stdout)
    return exit_status.DONE if all(r.ok for r in results) else exit_status.NO_HARDWARE


def _set_node_id(args: argparse.Namespace) -> int:
    from armcal.drivers.can_source import open_bus
    from armcal.drivers.commission import set_node_id

    backend, kwargs = source_config(args)
    _say_bus(backend, kwargs, args)
    if backend != "can":
        raise ConfigError("--set-node-id is for CANopen encoders (--transport can)")
    question = f"give the one encoder on the bus node-ID {args.set_node_id} (stored)?"
    if not args.yes and not _confirmed(question):
        print("not confirmed: nothing written", file=sys.stderr)
        return exit_status.BAD_INPUT
    bus = open_bus(kwargs["interface"], kwargs["channel"], **bus_options(kwargs))
    try:
        old_id = set_node_id(bus, args.set_node_id)
    except DriverError as err:
        print(f"node-ID not set: {err}", file=sys.stderr)
        return exit_status.NO_HARDWARE
    finally:
        bus.shutdown()
    was, new = "none" if old_id == 0xFF else str(old_id), args.set_node_id
    print(f"node-ID {was} -> {new}: stored; the encoder booted as node {new}")
    return exit_status.DONE


def commission_plan(nodes: list[CanNode], heartbeat_ms: int) -> str:
    """What ``--commission`` will change, node by node."""
    lines = []
    for n in nodes:
        mapped = ", ".join(_hex(m) for m in n.tpdo1_mapping) or "nothing"
        lines.append(
            f"node {n.node} (serial {n.serial_number}): TPDO1 COB-ID {_hex(n.tpdo1_cob_id)} -> "
            f"{_hex(0x180 + n.node)}, type {n.tpdo1_type} -> 1, maps {mapped} -> 0x60040020, "
            f"heartbeat {n.heartbeat_ms} -> {heartbeat_ms} ms, then store (0x1010:1 = save)"
        )
    return "\n".join(lines)


def _confirmed(question: str) -> bool:
    print(f"{question} [y/N] ", end="", flush=True)
    answer = sys.stdin.readline()
    return answer.strip().lower() in ("y", "yes")


def _reader(args: argparse.Namespace) -> tuple[ReopeningReader, str]:
    """The encoders, read through the one reopening reader, and how to name them."""
    backend, kwargs = source_config(args)
    _say_bus(backend, kwargs, args)
    where = kwargs.get("channel") or kwargs.get("port") or ""
    reader = ReopeningReader(
        lambda: open_source(backend, **kwargs),
        read_timeout_s=READ_TIMEOUT_S,
        answer_timeout_s=args.answer_timeout_s,
    )
    return reader, f"{backend} {where}".strip()


def sample_dict(sample: Sample, fault_counts: dict[str, int]) -> dict[str, Any]:
    """A sample as JSON-ready data, with the fault incidents counted so far."""
    return {
        "timestamp_s": sample.timestamp_s,
        "angles_deg": [round(float(a), 6) for a in sample.angles_deg],
        "counts": list(sample.counts),
        "status": [s.name or "OK" for s in sample.status],
        "sync_counter": sample.sync_counter,
        "poll_start_s": sample.poll_start_s,
        "poll_end_s": sample.poll_end_s,
        "events": [dataclasses.asdict(e) for e in sample.events],
        "fault_counts": dict(fault_counts),
    }


def sample_line(sample: Sample, fault_counts: dict[str, int]) -> str:
    angles = "  ".join(f"J{j}={a:9.4f}" for j, a in enumerate(sample.angles_deg, start=1))
    flagged = [
        f"J{j}:{s.name}" for j, s in enumerate(sample.status, start=1) if s.name not in (None, "OK")
    ]
    faults = sum(fault_counts.values())
    return f"{angles}  deg  {' '.join(flagged) or 'all OK'}  faults={faults}"


def _show(sample: Sample, fault_counts: dict[str, int], as_json: bool) -> None:
    if as_json:
        print(json.dumps(sample_dict(sample, fault_counts)), flush=True)
        return
    for event in sample.events:  # an incident's start, and its end
        if event.kind == LOST and event.end_s is not None:
            print(event.message, flush=True)  # "bus back after ..."
            continue
        over = "" if event.end_s is None else f" (over after {event.end_s - event.start_s:.2f} s)"
        print(f"fault{over}: {event.message}", flush=True)
    print(sample_line(sample, fault_counts), flush=True)


def run(args: argparse.Namespace, events: JobEvents) -> int:
    if args.write_config and not args.scan:
        raise ConfigError("--write-config goes with --scan")
    if args.joints and not (args.scan or args.commission):
        raise ConfigError("--joints goes with --scan or --commission")
    if args.scan:
        return _scan(args)
    if args.commission:
        return _commission(args)
    if args.set_node_id is not None:
        return _set_node_id(args)
    reader, where = _reader(args)
    period_s = 1.0 / args.refresh_hz
    next_s = 0.0
    told: set[int] = set()  # the incidents of failing reads and opens, each printed once
    try:
        with reader:
            while True:
                reading = reader.read()
                fault, sample = reading.fault, reading.sample
                if sample is None:
                    if fault is not None and fault.incident not in told:
                        told.add(fault.incident)
                        print(f"fault: {fault.message}", file=sys.stderr, flush=True)
                    continue
                if args.once or time.monotonic() >= next_s or sample.events:
                    next_s = time.monotonic() + period_s
                    _show(sample, reading.fault_counts, args.json)
                if args.once:
                    return 0
    except NoAnswerError as err:
        raise NoAnswerError(f"{where}: {err}") from err
    except KeyboardInterrupt:
        return 0
