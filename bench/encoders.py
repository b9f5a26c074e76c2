"""Encoder throughput: CANopen SYNC at 1 kHz on the virtual bus, and Modbus RTU at 115200 baud.

CAN: six simulated CiA 406 nodes and the driver share python-can's ``virtual`` bus in this
process; the driver produces SYNC at ``--sync-hz``. Prints coherent samples per second, poses
lost (incoherent SYNC windows, SYNC counter gaps, reader overruns) and the CPU time of the
reading side (the driver's receive and SYNC threads plus the thread calling ``read``) against
one core. Target: no sample lost at 1 kHz, under half a core.

Modbus: six simulated encoders on a pty whose answers are held back as a real 115200-baud line
would; prints samples per second against the line's theoretical limit (request and response
characters of 11 bits plus two t3.5 silences per encoder, zero turnaround).

    .venv/bin/python bench/encoders.py [--seconds 30] [--modbus-seconds 5]
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import threading
import time
from pathlib import Path

import numpy as np

from drivers import modbus_codec as mb
from drivers.can_source import CanEncoderSource
from drivers.serial_source import ModbusEncoderSource
from sim_fixtures.can_encoders import SimCanEncoders
from sim_fixtures.modbus_encoders import PtyModbusServer, SimModbusLine


def smooth_motion(t_s: float) -> np.ndarray:
    return 30.0 * np.sin(0.5 * t_s + np.arange(6))


def thread_cpu_s(*threads: threading.Thread) -> float:
    """CPU seconds used so far by these (running) threads."""
    total = 0.0
    for thread in threads:
        if thread.ident is not None and thread.is_alive():
            total += time.clock_gettime(time.pthread_getcpuclockid(thread.ident))
    return total


def stand_in_for_hardware(thread: threading.Thread) -> bool:
    """Give the simulated nodes' thread real-time priority, where allowed (root, CAP_SYS_NICE).

    Real encoders latch and answer within microseconds of a SYNC; the simulated ones are a
    thread of this interpreter that the scheduler may leave waiting past the next SYNC at 1 kHz,
    which then costs poses the driver did not lose. The driver's own threads keep the normal
    priority. Returns whether the priority was granted.
    """
    try:
        os.sched_setscheduler(thread.native_id, os.SCHED_FIFO, os.sched_param(10))
    except (PermissionError, OSError, AttributeError):
        return False
    return True


def bench_can(seconds: float, sync_hz: float) -> dict:
    channel = "bench-encoders"
    with (
        SimCanEncoders(smooth_motion, channel=channel) as sim,
        CanEncoderSource(interface="virtual", channel=channel, sync_rate_hz=sync_hz) as source,
    ):
        source.read(1.0)
        time.sleep(0.2)  # let the SYNC timer settle
        fresh_s = time.time()
        while source.read(1.0).timestamp_s < fresh_s:
            pass  # what queued up before the measurement
        reader = threading.current_thread()
        workers = [t for t in threading.enumerate() if t.name.startswith("armcal-can-")]
        simulator = [t for t in threading.enumerate() if t.name == "armcal-sim-can"]
        realtime = [stand_in_for_hardware(t) for t in simulator]
        lost0, overrun0, syncs0 = source.samples_lost, source.samples_overrun, sim.syncs_seen
        late0 = sim.answered_late
        cpu0, sim_cpu0 = thread_cpu_s(reader, *workers), thread_cpu_s(*simulator)
        wall0 = time.monotonic()
        counters = []
        while time.monotonic() - wall0 < seconds:
            counters.append(source.read(1.0).sync_counter or 0)
        wall_s = time.monotonic() - wall0
        cpu_s = thread_cpu_s(reader, *workers) - cpu0
        sim_cpu_s = thread_cpu_s(*simulator) - sim_cpu0
        syncs = sim.syncs_seen - syncs0
        late = sim.answered_late - late0
        lost = source.samples_lost - lost0
        overrun = source.samples_overrun - overrun0
        gaps = sum((b - a - 1) % 240 for a, b in itertools.pairwise(counters))
        faults = dict(source.fault_counts)
    return {
        "sync_hz": sync_hz,
        "seconds": round(wall_s, 2),
        "syncs_seen_by_nodes": syncs,
        "syncs_per_s": syncs / wall_s,
        "coherent_samples": len(counters),
        "coherent_samples_per_s": len(counters) / wall_s,
        "samples_lost_incoherent": lost,
        "samples_lost_overrun": overrun,
        "syncs_answered_late_by_simulation": late,
        "load_average_1min": os.getloadavg()[0],
        "sync_counter_gaps_in_delivered": gaps,
        "reading_side_cpu_cores": cpu_s / wall_s,
        "simulated_nodes_cpu_cores": sim_cpu_s / wall_s,
        "simulated_nodes_realtime_priority": all(realtime),
        "fault_counts": faults,
    }


def bench_modbus(seconds: float, baudrate: int = 115200) -> dict:
    line = SimModbusLine(smooth_motion, baudrate=baudrate)
    with (
        PtyModbusServer(line) as server,
        ModbusEncoderSource(
            port=server.path,
            baudrate=baudrate,
            parity="N",  # a pty carries no parity; the emulated timing counts 11 bits a char
            counts_per_rev=1 << 17,
            status_offset=2,
        ) as source,
    ):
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
    args = parser.parse_args()
    can_fig = bench_can(args.seconds, args.sync_hz)
    print(
        f"CAN, virtual bus, six CiA 406 nodes, SYNC {can_fig['sync_hz']:.0f} Hz, "
        f"{can_fig['seconds']} s:"
    )
    print(f"  coherent samples/s      : {can_fig['coherent_samples_per_s']:9.1f}")
    print(
        f"  samples lost            : {can_fig['samples_lost_incoherent']} incoherent, "
        f"{can_fig['samples_lost_overrun']} overrun, "
        f"{can_fig['sync_counter_gaps_in_delivered']} SYNC counter gaps "
        f"(of {can_fig['syncs_seen_by_nodes']} SYNCs, {can_fig['syncs_per_s']:.1f}/s)"
    )
    late = can_fig["syncs_answered_late_by_simulation"]
    unexplained = max(0, can_fig["samples_lost_incoherent"] - 2 * late)
    print(
        f"  ... explained by        : {late} SYNCs the simulated nodes (same interpreter) "
        f"answered after the next SYNC, 2 poses each; {unexplained} not explained by that"
    )
    print(f"  reading side CPU        : {can_fig['reading_side_cpu_cores']:9.2f} cores")
    print(
        f"  simulated nodes CPU     : {can_fig['simulated_nodes_cpu_cores']:9.2f} cores "
        f"(real-time priority: {'yes' if can_fig['simulated_nodes_realtime_priority'] else 'no'})"
    )
    print(
        f"  load average (1 min)    : {can_fig['load_average_1min']:9.2f} on {os.cpu_count()} CPUs"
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
    main()
