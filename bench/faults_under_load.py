"""The README's main job (its guided ``armcal calibrate --simulate`` line), run several times
while other processes keep cores busy: a fault-free simulated arm must report 0 faults.

The simulated encoders run in their own process (``armcal.sim_fixtures.device``), so a busy host can
delay them only as it would delay any device's driver, not make healthy encoders look silent.
For each run: wall time, poses, fault incidents by kind (from the journal), and F of the written
parameters against the simulated noise floor. Also the load average before and after, since
the machine is shared.

    .venv/bin/python bench/faults_under_load.py [--runs 3] [--busy-cores 1]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from encoders import busy_cores  # the one busy-loop helper of the benchmarks
from main_job import readme_command  # the README's own line, so the two cannot drift

from armcal.base.blas import limit_blas_threads

MAIN_JOB = ["calibrate", *readme_command("calibrate")]


def run_once(folder: Path) -> dict:
    out = folder / "params.toml"
    load_before = os.getloadavg()[0]
    start_s = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "armcal", *MAIN_JOB, "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    wall_s = time.monotonic() - start_s
    journal = json.loads((folder / "params.journal.json").read_text())
    floor = re.search(r"identified [0-9.]+ mm \(([0-9.]+) x the floor\)", done.stdout)
    return {
        "exit_status": done.returncode,
        "wall_s": round(wall_s, 1),
        "poses": len(journal["poses"]),
        "fault_incidents": journal["fault_counts"],
        "faults": sum(journal["fault_counts"].values()),
        "fault_messages": [f["message"] for f in journal["faults"]],
        "F_over_floor": float(floor.group(1)) if floor else None,
        "load_average_before": round(load_before, 2),
        "load_average_after": round(os.getloadavg()[0], 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--busy-cores", type=int, default=1, help="cores kept busy meanwhile")
    args = parser.parse_args()
    runs = []
    with busy_cores(args.busy_cores):
        for i in range(args.runs):
            with tempfile.TemporaryDirectory(prefix="armcal-faults-") as folder:
                fig = run_once(Path(folder))
            runs.append(fig)
            print(
                f"run {i + 1}: exit {fig['exit_status']}, {fig['wall_s']} s, {fig['poses']} poses, "
                f"{fig['faults']} faults {fig['fault_incidents'] or ''}, "
                f"F {fig['F_over_floor']} x the floor, load {fig['load_average_before']} -> "
                f"{fig['load_average_after']} on {os.cpu_count()} CPUs "
                f"({args.busy_cores} kept busy by a busy loop)"
            )
            for message in fig["fault_messages"]:
                print(f"    fault: {message}")
    out = Path(__file__).parent / "results" / "faults_under_load.json"
    out.write_text(json.dumps({"busy_cores": args.busy_cores, "runs": runs}, indent=2) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
