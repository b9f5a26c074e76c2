"""The README's guided main job, judged on the simulated arm's truth.

Runs the README's ``armcal calibrate --simulate`` line (guided, with a target) in a child
process, timing it, then its ``armcal verify --simulate`` line at verification seats no
calibration seat uses, and judges the written parameters against the simulated arm's true ones
at the eight cone points of :mod:`armcal.sim_fixtures.truth` (noise-free poses of the true arm: only
the parameter error shows). Prints, per seed: wall time, poses, the predicted accuracy at the
end, the truth's median parameter-induced F and worst length error between the eight points,
the verification's figures. Done when (issue 7): median F <= 3 um, worst length error <= 6 um,
<= 120 s. Issue 26: the truth's worst length error at new points, the eight and twelve more
spread over the whole reach of the true arm, within the target the run reported reaching.

    .venv/bin/python bench/main_job.py [--seeds 0,1] [--out bench/results/main_job.json]
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from armcal.acquisition.journal import read_journal
from armcal.base.blas import limit_blas_threads
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.profile import load_profile
from armcal.sim_fixtures.arm import true_parameters
from armcal.sim_fixtures.truth import judge, point_errors, reach_poses

README = Path(__file__).resolve().parent.parent / "README.md"


def readme_command(command: str) -> list[str]:
    """The options of the README's ``armcal COMMAND --simulate`` line, without ``--out``."""
    line = next(
        part
        for text in README.read_text().splitlines()
        for part in text.split("&&")
        if f"armcal {command} --simulate" in part
    )
    words = shlex.split(line.split(f"armcal {command}", 1)[1])
    if "--out" in words:
        i = words.index("--out")
        del words[i : i + 2]
    return words


def run_seed(folder: Path, seed: int) -> dict:
    armcal = [sys.executable, "-m", "armcal"]
    main_job, verify_job = readme_command("calibrate"), readme_command("verify")
    i = verify_job.index("--params")
    del verify_job[i : i + 2]
    params = folder / f"params-{seed}.toml"
    start_s = time.monotonic()
    calibrate = subprocess.run(
        [*armcal, "calibrate", *main_job, "--sim-seed", str(seed), "--out", str(params)],
        capture_output=True,
        text=True,
    )
    elapsed_s = time.monotonic() - start_s
    if calibrate.returncode != 0:
        raise SystemExit(f"calibrate failed ({calibrate.returncode}):\n{calibrate.stderr[-3000:]}")
    verify = subprocess.run(
        [
            *armcal,
            "verify",
            "--params",
            str(params),
            *verify_job,
            "--sim-seed",
            str(seed),
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    if verify.returncode not in (0, 1):
        raise SystemExit(f"verify failed ({verify.returncode}):\n{verify.stderr[-3000:]}")
    written = read_parameter_file(params)
    journal = read_journal(params.with_suffix(".journal.json"))
    true_arm = true_parameters(load_profile(), seed)
    truth = judge(true_arm, written.parameters)
    reach = reach_poses(true_arm, seed=9000 + seed)
    over_reach = point_errors(
        written.parameters, reach.readings_deg, reach.point_index, reach.points_mm
    )
    guidance = journal.runs[-1].get("guidance", {})
    checked = json.loads(verify.stdout)
    return {
        "seed": seed,
        "time_s": round(elapsed_s, 1),
        "poses": len(journal.poses),
        "seat_counts": {s: sum(p.seat == s for p in journal.poses) for s in "ABCD"},
        "target_reached": guidance.get("reached"),
        "predicted_worst_point_um": guidance.get("worst_point_um"),
        "predicted_worst_length_um": guidance.get("worst_length_um"),
        "median_update_ms": _median(guidance.get("update_ms", [])),
        "truth_median_f_um": round(truth.median_f_um, 2),
        "truth_worst_length_um": round(truth.worst_length_um, 2),
        "truth_worst_length_reach_um": round(over_reach.worst_length_um, 2),
        "target_um": guidance.get("target_um"),
        "verify_passed": checked["passed"],
        "verify_max_deviation_um": round(
            1000 * max(s["max_deviation_mm"] for s in checked["seats"]), 1
        ),
        "verify_length_error_um": round(1000 * checked["lengths"][0]["error_mm"], 1),
    }


def _within(row: dict) -> bool | None:
    """The truth's worst length error, at both sets of new points, within the reported bound."""
    bound = max(row["predicted_worst_point_um"] or 0.0, row["predicted_worst_length_um"] or 0.0)
    if not bound:
        return None
    return max(row["truth_worst_length_um"], row["truth_worst_length_reach_um"]) <= bound


def _median(values: list[float]) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    return ordered[len(ordered) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", default="0,1", help="simulated arms to run (comma separated)")
    parser.add_argument("--out", help="also write the results as JSON here")
    parser.add_argument("--keep", metavar="DIR", help="keep the parameter files and journals here")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for seed in (int(s) for s in args.seeds.split(",")):
            row = run_seed(folder, seed)
            rows.append(row)
            print(json.dumps(row), flush=True)
    print(
        "seed  time_s  poses  reached  pred_point_um  pred_length_um  truth_median_F_um  "
        "truth_worst_length_um  reach_um  within  verify"
    )
    for r in rows:
        print(
            f"{r['seed']:4d}  {r['time_s']:6.1f}  {r['poses']:5d}  {r['target_reached']!s:7}  "
            f"{r['predicted_worst_point_um']:13.1f}  {r['predicted_worst_length_um'] or 0:14.1f}  "
            f"{r['truth_median_f_um']:17.2f}  {r['truth_worst_length_um']:21.2f}  "
            f"{r['truth_worst_length_reach_um']:8.2f}  {_within(r)!s:6}  "
            f"{'pass' if r['verify_passed'] else 'FAIL'} ({r['verify_max_deviation_um']} um, "
            f"{r['verify_length_error_um']:+} um)"
        )
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    limit_blas_threads()
    main()
