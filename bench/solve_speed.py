"""How long ``armcal solve`` (default mcso+lm) takes as the poses grow: the swarm's subset rule.

The swarm runs on at most 200 poses per seat (armcal.calib.subset: farthest-point sampling in joint
space), least squares and every figure on all poses. The requirement (issue 7): 2 x 8000 poses
take at most 3 times as long as 2 x 200. Also F on all poses, and the predicted accuracy.

    nice .venv/bin/python bench/solve_speed.py
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from armcal.base.blas import limit_blas_threads
from armcal.calib.identify import identify
from armcal.calib.profile import load_profile
from armcal.calib.residuals import LengthReference
from armcal.sim_fixtures.arm import simulate_capture

COUNTS = (200, 1000, 8000)


def main() -> None:
    profile = load_profile()
    rows = []
    for n in COUNTS:
        sim = simulate_capture(
            profile, seats=["A", "B"], n_per_seat=n, seed=3, lengths_mm={("A", "B"): 300.0}
        )
        refs = (LengthReference("A", "B", sim.lengths_mm[("A", "B")]),)
        t0, c0 = time.perf_counter(), time.process_time()
        result = identify(sim.data, profile, lengths=refs)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        rows.append(
            {
                "poses": len(sim.data),
                "time_s": wall,
                "cpu_s": cpu,
                "objective_after_mm": result.written["after"].objective_mm,
                "predicted_worst_point_um": result.accuracy.worst_point_um,
                "predicted_worst_length_um": result.accuracy.worst_length_um,
            }
        )
        print(
            f"2 x {n:5d} poses: {wall:6.2f} s ({cpu:5.2f} s CPU), "
            f"F {rows[-1]['objective_after_mm']:.4f} mm, "
            f"predicted worst point {result.accuracy.worst_point_um:.1f} um (2 sigma)",
            flush=True,
        )
    ratio = rows[-1]["time_s"] / rows[0]["time_s"]
    cpu_ratio = rows[-1]["cpu_s"] / rows[0]["cpu_s"]
    print(
        f"2 x {COUNTS[-1]} over 2 x {COUNTS[0]}: {ratio:.2f} x wall, {cpu_ratio:.2f} x CPU "
        "(at most 3 x required)"
    )
    out = Path(__file__).parent / "results" / "solve_speed.json"
    doc = {"rows": rows, "ratio": ratio, "cpu_ratio": cpu_ratio}
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
