"""How long ``armcal encoders --scan`` takes: a full CAN scan (node IDs 1..127) and a full Modbus
scan (addresses 1..247) against the simulated encoders in their own process
(:class:`armcal.sim_fixtures.device.SimulatedDevice`), as real encoders are separate devices.

CAN: six nodes on SocketCAN ``vcan0`` where it exists, else the ``armcal_sim`` bus; prints the
seconds per scan (of which 1.2 s is listening for heartbeats), the nodes found and the load
average. Modbus: six encoders on a pty whose answers are held back as a 115200-baud line would.

    .venv/bin/python bench/scan.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from armcal.base.blas import limit_blas_threads
from armcal.drivers.scan import scan_can, scan_modbus
from armcal.sim_fixtures.device import SimulatedDevice, SimulatorSettings

RESULTS = Path(__file__).parent / "results" / "scan.json"


T = TypeVar("T")


def _timed(scan: Callable[[], T], repeats: int) -> tuple[list[float], T]:
    times = []
    for _ in range(repeats):
        started_s = time.perf_counter()
        result = scan()
        times.append(time.perf_counter() - started_s)
    return times, result


def main() -> None:
    limit_blas_threads()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    figures: dict[str, object] = {"load_average": os.getloadavg()[0]}
    with SimulatedDevice(SimulatorSettings("can")) as device:
        kwargs = device.driver_kwargs
        times, can_scan = _timed(
            lambda: scan_can(kwargs["interface"], kwargs["channel"]), args.repeats
        )
    found = [n.node for n in can_scan.nodes]  # type: ignore[attr-defined]
    print(
        f"CAN scan of IDs 1..127 on {kwargs['interface']}: median {statistics.median(times):.2f} s"
        f" (min {min(times):.2f}, max {max(times):.2f}), nodes found {found}"
    )
    figures["can"] = {"interface": kwargs["interface"], "seconds": times, "found": found}
    with SimulatedDevice(SimulatorSettings("serial", baudrate=115200)) as device:
        kwargs = device.driver_kwargs
        line = {k: kwargs[k] for k in ("port", "baudrate", "parity")}
        times, modbus_scan = _timed(lambda: scan_modbus(**line), max(1, args.repeats // 2))
    found = [d.address for d in modbus_scan.devices]  # type: ignore[attr-defined]
    print(
        f"Modbus scan of addresses 1..247 at 115200 baud: median {statistics.median(times):.2f} s,"
        f" addresses found {found}"
    )
    figures["modbus"] = {"baudrate": 115200, "seconds": times, "found": found}
    print(f"load average {figures['load_average']:.1f}")
    RESULTS.write_text(json.dumps(figures, indent=1) + "\n")


if __name__ == "__main__":
    main()
