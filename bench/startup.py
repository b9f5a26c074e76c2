"""Start-up time of every armcal command, side by side with ``import numpy, can``.

``armcal --help``, ``armcal --version``, ``armcal CMD --help`` for every command of
:data:`armcal.cli.COMMANDS`, and ``history`` on an empty database, each started afresh (a new
interpreter, the kernels' cache warm) ``--repeat`` times, interleaved with the baseline so a
busy machine slows both alike; the median wall time and CPU time are printed with their
ratios to the baseline's. The goal: every one within 1.5 x (issue 22), in wall time on an idle
machine; on a busy one the CPU time's ratio is the steadier figure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from armcal.cli import COMMANDS

BASELINE = [sys.executable, "-c", "import numpy, can"]
#: Goal: each command within this many times the baseline.
GOAL = 1.5


def started(db: str) -> dict[str, list[str]]:
    """Each command timed, by its label: its arguments to ``python -m armcal``."""
    runs = {"armcal --help": ["--help"], "armcal --version": ["--version"]}
    runs |= {f"armcal {name} --help": [name, "--help"] for name in COMMANDS}
    runs["armcal history (empty db)"] = ["history", "--db", db]
    return runs


def timed(command: list[str]) -> tuple[float, float]:
    """The wall time of ``command`` and the CPU time (user + system) its process took (s): on a
    busy machine the wall time waits for a core, the CPU time much less."""
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, _, usage = os.wait4(process.pid, 0)
    process.returncode = 0  # reaped here
    return time.perf_counter() - start, usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        runs = started(f"{folder}/records.sqlite")
        base: list[tuple[float, float]] = []
        took: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
        for _ in range(args.repeat):
            for name, argv in runs.items():
                base.append(timed(BASELINE))
                took[name].append(timed([sys.executable, "-m", "armcal", *argv]))
        wall0, cpu0 = (statistics.median(t[i] for t in base) for i in (0, 1))
        print(f"load average {os.getloadavg()[0]:.1f}; medians of {args.repeat} starts each")
        print(f"{'':36s} {'wall':>7s} {'ratio':>6s} {'cpu':>7s} {'ratio':>6s}")
        label = 'python -c "import numpy, can"'
        print(f"{label:36s} {wall0:6.3f}s {1:5.2f}x {cpu0:6.3f}s {1:5.2f}x")
        for name, times in took.items():
            wall, cpu = (statistics.median(t[i] for t in times) for i in (0, 1))
            mark = "" if wall / wall0 <= GOAL else f"  above the {GOAL} x goal"
            ratios = f"{wall / wall0:5.2f}x {cpu:6.3f}s {cpu / cpu0:5.2f}x"
            print(f"{name:36s} {wall:6.3f}s {ratios}{mark}")


if __name__ == "__main__":
    main()
