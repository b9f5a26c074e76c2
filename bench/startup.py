"""Start-up time of armcal's quick commands, side by side with ``import numpy, can``.

Each command is started afresh (a new interpreter, the kernels' cache warm) ``--repeat`` times;
the median wall time is printed with its ratio to the baseline. The goal: ``armcal --help``,
``fk --help``, ``encoders --help`` and ``history`` within 1.5 x the baseline.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time

BASELINE = [sys.executable, "-c", "import numpy, can"]
COMMANDS = {
    "armcal --help": ["--help"],
    "armcal fk --help": ["fk", "--help"],
    "armcal encoders --help": ["encoders", "--help"],
    "armcal history --help": ["history", "--help"],
    "armcal history (empty db)": ["history", "--db", "{db}"],
    "armcal solve --help": ["solve", "--help"],
}


def wall_s(command: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        db = f"{folder}/records.sqlite"
        base = wall_s(BASELINE, args.repeat)
        label = 'python -c "import numpy, can"'
        print(f"{label:32s} {base:6.3f} s  1.00 x")
        for name, argv in COMMANDS.items():
            argv = [a.format(db=db) for a in argv]
            took = wall_s([sys.executable, "-m", "armcal", *argv], args.repeat)
            print(f"{name:32s} {took:6.3f} s  {took / base:4.2f} x")


if __name__ == "__main__":
    main()
