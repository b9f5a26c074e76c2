"""Start-up time of every armcal command, side by side with ``import numpy, can``.

``armcal --help``, ``armcal --version``, ``armcal CMD --help`` for every command of
:data:`armcal.cli.COMMANDS`, and ``history`` on an empty database, each started afresh (a new
interpreter, the kernels' cache warm) ``--repeat`` times, interleaved with the baseline so a
busy machine slows both alike; the median wall time is printed with its ratio to the baseline's
median. The goal: every one within 1.5 x (issue 22).
"""

from __future__ import annotations

import argparse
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


def wall_s(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        runs = started(f"{folder}/records.sqlite")
        base: list[float] = []
        took: dict[str, list[float]] = {name: [] for name in runs}
        for _ in range(args.repeat):
            for name, argv in runs.items():
                base.append(wall_s(BASELINE))
                took[name].append(wall_s([sys.executable, "-m", "armcal", *argv]))
        base_s = statistics.median(base)
        label = 'python -c "import numpy, can"'
        print(f"{label:36s} {base_s:6.3f} s  1.00 x")
        for name, times in took.items():
            median = statistics.median(times)
            ratio = median / base_s
            mark = "" if ratio <= GOAL else f"  above the {GOAL} x goal"
            print(f"{name:36s} {median:6.3f} s  {ratio:4.2f} x{mark}")


if __name__ == "__main__":
    main()
