"""Encoder throughput: CANopen SYNC at 1 kHz, and Modbus RTU at 115200 baud, against the
simulated encoders running in their own process
(:class:`armcal.sim_fixtures.device.SimulatedDevice`), as real encoders are separate devices.

CAN: six simulated CiA 406 nodes in the child process, on SocketCAN ``vcan0`` where it exists,
else on the ``armcal_sim`` bus between processes; the driver produces SYNC at ``--sync-hz``.
Prints coherent samples per second, poses lost (incoherent SYNC windows, SYNC counter gaps,
reader overruns) with the fault incidents by kind, the CPU time of the reading side (the
driver's receive and SYNC threads plus the thread calling ``read``) and of the simulator
process, and the load average the figures were measured under (the machine is shared).
``--busy-cores N`` keeps N cores busy with plain busy loops in other processes meanwhile.

Modbus: six simulated encoders on a pty whose answers are held back as a real 115200-baud line
would; prints samples per second against the line's theoretical limit (request and response
characters of 11 bits plus two t3.5 silences per encoder, zero turnaround).

    .venv/bin/python bench/encoders.py [--seconds 30] [--modbus-seconds 5] [--busy-cores 1]
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import itertools
import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from armcal.base.blas import limit_blas_threads
from armcal.drivers import modbus_codec as mb
from armcal.drivers.can_source import CanEncoderSource
from armcal.drivers.serial_source import ModbusEncoderSource
from armcal.sim_fixtures.device import SimulatedDevice, SimulatorSettings


def thread_cpu_s(*threads: threading.Thread) -> float:
    """CPU seconds used so far by these (running) threads."""
    total = 0.0
    for thread in threads:
        if thread.ident is not None and thread.is_alive():
            total += time.clock_gettime(time.pthread_getcpuclockid(thread.ident))
    return total


def process_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) used so far by process ``pid``, all its threads."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@contextlib.contextmanager
def busy_cores(count: int) -> Iterator[None]:
    """``count`` other processes each keeping one core busy with a plain loop."""
    loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        yield
    finally:
        for loop in loops:
            loop.kill()
            loop.wait()


def bench_can(seconds: float, sync_hz: float) -> dict:
    with (
        SimulatedDevice(SimulatorSettings("can")) as device,
        CanEncoderSource(**device.driver_kwargs, sync_rate_hz=sync_hz) as source,
    ):
        assert device.pid is not None
        source.read(2.0)
        time.sleep(0.2)  # let the SYNC timer settle
        fresh_s = time.time()
        while source.read(1.0).timestamp_s < fresh_s:
            pass  # what queued up before the measurement
        reader = threading.current_thread()
        workers = [t for t in threading.enumerate() if t.name.startswith("armcal-can-")]
        lost0, overrun0 = source.samples_lost, source.samples_overrun
        windows0 = source.samples_coherent + source.samples_lost
        faults0 = collections.Counter(source.fault_counts)
        cpu0, sim_cpu0 = thread_cpu_s(reader, *workers), process_cpu_s(device.pid)
        wall0 = time.monotonic()
        counters = []
        while time.monotonic() - wall0 < seconds:
            counters.append(source.read(1.0).sync_counter or 0)
        wall_s = time.monotonic() - wall0
        cpu_s = thread_cpu_s(reader, *workers) - cpu0
        sim_cpu_s = process_cpu_s(device.pid) - sim_cpu0
        windows = source.samples_coherent + source.samples_lost - windows0
        lost = source.samples_lost - lost0
        overrun = source.samples_overrun - overrun0
        gaps = sum((b - a - 1) % 240 for a, b in itertools.pairwise(counters))
        faults = dict(collections.Counter(source.fault_counts) - faults0)
        transport = f"{device.driver_kwargs['interface']} {device.driver_kwargs['channel']}"
    return {
        "sync_hz": sync_hz,
        "transport": transport,
        "seconds": round(wall_s, 2),
        "sync_windows": windows,
        "syncs_per_s": windows / wall_s,
        "coherent_samples": len(counters),
        "coherent_samples_per_s": len(counters) / wall_s,
        "samples_lost_incoherent": lost,
        "samples_lost_overrun": overrun,
        "sync_counter_gaps_in_delivered": gaps,
        "fault_incidents": faults,
        "load_average_1min": os.getloadavg()[0],
        "reading_side_cpu_cores": cpu_s / wall_s,
        "simulator_process_cpu_cores": sim_cpu_s / wall_s,
    }


def bench_modbus(seconds: float, baudrate: int = 115200) -> dict:
    with (
        SimulatedDevice(
            SimulatorSettings("serial", counts_per_rev=1 << 17, baudrate=baudrate)
        ) as device,
        ModbusEncoderSource(**device.driver_kwargs) as source,  # parity N: a pty has none;
    ):  # the emulated timing counts 11 bits a character
        source.read(1.0)
        n, start = 0, time.monotonic()
        while time.monotonic() - start < seconds:
            source.read(1.0)
            n += 1
        wall_s = time.monotonic() - start
        count = source.count
    limit_hz = 1.0 / mb.poll_time_s(baudrate, count)
    return {
        "baudrate": baudrate,
        "registers_per_encoder": count,
        "samples": n,
        "samples_per_s": n / wall_s,
        "theoretical_samples_per_s": limit_hz,
        "fraction_of_limit": n / wall_s / limit_hz,
        "fault_counts": dict(source.fault_counts),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="CAN measurement time")
    parser.add_argument("--sync-hz", type=float, default=1000.0, help="SYNC rate")
    parser.add_argument("--modbus-seconds", type=float, default=5.0, help="Modbus time")
    parser.add_argument(
        "--busy-cores", type=int, default=0, help="cores kept busy by other processes meanwhile"
    )
    args = parser.parse_args()
    with busy_cores(args.busy_cores):
        can_fig = bench_can(args.seconds, args.sync_hz)
        can_fig["busy_cores"] = args.busy_cores
        print(
            f"CAN, simulated nodes in their own process on {can_fig['transport']}, "
            f"SYNC {can_fig['sync_hz']:.0f} Hz, {can_fig['seconds']} s, "
            f"{args.busy_cores} core(s) kept busy:"
        )
        print(f"  coherent samples/s      : {can_fig['coherent_samples_per_s']:9.1f}")
        print(
            f"  poses lost              : {can_fig['samples_lost_incoherent']} incoherent, "
            f"{can_fig['samples_lost_overrun']} overrun, "
            f"{can_fig['sync_counter_gaps_in_delivered']} SYNC counter gaps "
            f"(of {can_fig['sync_windows']} SYNC windows, {can_fig['syncs_per_s']:.1f}/s)"
        )
        print(f"  fault incidents         : {can_fig['fault_incidents'] or 'none'}")
        print(f"  reading side CPU        : {can_fig['reading_side_cpu_cores']:9.2f} cores")
        print(f"  simulator process CPU   : {can_fig['simulator_process_cpu_cores']:9.2f} cores")
        print(
            f"  load average (1 min)    : {can_fig['load_average_1min']:9.2f} "
            f"on {os.cpu_count()} CPUs"
        )
    mb_fig = bench_modbus(args.modbus_seconds)
    print(f"Modbus RTU, {mb_fig['baudrate']} baud (emulated on a pty), six encoders:")
    print(
        f"  samples/s               : {mb_fig['samples_per_s']:9.1f} of "
        f"{mb_fig['theoretical_samples_per_s']:.1f} theoretical "
        f"({100 * mb_fig['fraction_of_limit']:.0f} %), "
        f"{mb_fig['registers_per_encoder']} registers per encoder"
    )
    out = Path(__file__).parent / "results" / "encoders.json"
    out.write_text(json.dumps({"can": can_fig, "modbus": mb_fig}, indent=2) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
