"""Does the predicted accuracy (armcal.calib.volumetric) match the truth? Simulated sessions, truth
known.

Each session simulates a capture of a seeded true arm (encoder noise 0.0005 deg, seating 2 um),
identifies it by least squares (``lm``: the default ``mcso+lm`` ends in the same fit, the swarm
only finds its basin) and predicts the accuracy at the profile's test points. The truth: the same
test points reached by noise-free poses of the true arm (the prediction's wrist orientations),
computed with the identified parameters:

- per test point, the actual rms deviation of the tips from their mean against the predicted
  1 sigma (``ratio`` = actual / predicted; the 2 sigma bound covers when actual <= 2 predicted);
- per bar between test points (sessions with a length reference), the actual length error
  against its predicted 1 sigma (a Gaussian gives |error| / sigma a median of 0.67 and covers
  95 % within 2 sigma).

The pass criteria (issue 7): over all test points of all sessions the median ratio lies in
[0.5, 2] and the 2 sigma bound covers at least 90 %. Also the time of one prediction update.

    nice .venv/bin/python bench/volumetric.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from armcal.base.blas import limit_blas_threads
from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.profile import load_profile
from armcal.calib.residuals import LengthReference
from armcal.calib.volumetric import predict_from_data
from armcal.sim_fixtures.arm import simulate_capture
from armcal.sim_fixtures.truth import judge_at_test_points

PROFILES = Path(__file__).resolve().parents[1] / "calib" / "profiles"
BAR_MM = 300.0
#: (seats, bars as (first, second) seat pairs, poses per seat); each for both profiles, two seeds.
CONFIGS = [
    ("A", (), 60),
    ("A", (), 200),
    ("ABC", (), 50),
    ("AB", (("A", "B"),), 30),
    ("AB", (("A", "B"),), 100),
    ("AB", (("A", "B"),), 200),
    ("ABCD", (("A", "B"),), 40),
    ("ABCD", (("A", "B"), ("C", "B")), 120),
]
SEEDS = (11, 12)
#: Pose counts (seats x poses per seat) at which one prediction update is timed.
TIMED = (("AB", 40), ("ABCD", 50), ("ABCD", 200), ("AB", 2000))


def run_session(profile_name: str, seats: str, bars, n: int, seed: int) -> dict:
    profile = load_profile(PROFILES / f"{profile_name}.toml")
    lengths_mm = {bar: BAR_MM for bar in bars}
    sim = simulate_capture(
        profile, seats=list(seats), n_per_seat=n, seed=seed, lengths_mm=lengths_mm
    )
    refs = tuple(LengthReference(a, b, sim.lengths_mm[(a, b)]) for a, b in bars)
    result = identify(
        sim.data, profile, lengths=refs, settings=IdentifySettings(algorithm="lm", seed=seed)
    )
    pred = result.accuracy
    actual = judge_at_test_points(profile, sim.truth, result.parameters)
    ratio = actual.rms_um / pred.point_sigma_um
    row = {
        "profile": profile_name,
        "seats": seats,
        "bars": ["-".join(b) for b in bars],
        "poses_per_seat": n,
        "seed": seed,
        "held": result.held,
        "predicted_median_point_um": pred.median_point_um,
        "predicted_worst_point_um": pred.worst_point_um,
        "actual_median_point_um": float(2 * np.median(actual.rms_um)),
        "actual_worst_point_um": float(2 * actual.rms_um.max()),
        "actual_median_f_um": actual.median_f_um,
        "predicted_median_f_um": float(np.median(pred.point_f_um)),
        "point_ratios": np.round(ratio, 4).tolist(),
    }
    if pred.length_sigma_um is not None:
        z = np.abs(actual.length_error_um) / pred.length_sigma_um
        row |= {
            "predicted_worst_length_um": pred.worst_length_um,
            "actual_worst_length_um": actual.worst_length_um,
            "length_z": np.round(z, 4).tolist(),
        }
    return row


def time_updates(profile_name: str) -> list[dict]:
    """Wall time of one prediction update (free set and noise known: what a capture repeats)."""
    profile = load_profile(PROFILES / f"{profile_name}.toml")
    rows = []
    for seats, n in TIMED:
        sim = simulate_capture(
            profile, seats=list(seats), n_per_seat=n, seed=5, lengths_mm={("A", "B"): BAR_MM}
        )
        refs = (LengthReference("A", "B", sim.lengths_mm[("A", "B")]),)
        result = identify(sim.data, profile, lengths=refs, settings=IdentifySettings("lm"))
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            predict_from_data(profile, result.parameters, sim.data, lengths=refs, free=result.free)
            times.append(time.perf_counter() - t0)
        rows.append(
            {"profile": profile_name, "poses": len(sim.data), "update_ms": 1000 * min(times)}
        )
    return rows


def summarise(rows: list[dict]) -> dict:
    ratios = np.concatenate([r["point_ratios"] for r in rows])
    z = np.concatenate([r["length_z"] for r in rows if "length_z" in r])
    return {
        "sessions": len(rows),
        "test_points": len(ratios),
        "median_point_ratio": float(np.median(ratios)),
        "point_coverage_2sigma": float(np.mean(ratios <= 2.0)),
        "bars": len(z),
        "median_length_z": float(np.median(z)),
        "length_coverage_2sigma": float(np.mean(z <= 2.0)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="one seed, no timing")
    args = parser.parse_args()
    rows = []
    print(
        f"{'arm':9} {'seats':5} {'bars':9} {'n':>4} {'seed':>4}  point 2s um pred/actual "
        f"(median, worst)  ratio med  cover  length 2s worst pred/actual  cover"
    )
    for profile_name in ("table1", "portable"):
        for seats, bars, n in CONFIGS:
            for seed in SEEDS[:1] if args.quick else SEEDS:
                row = run_session(profile_name, seats, bars, n, seed)
                rows.append(row)
                ratios = np.array(row["point_ratios"])
                line = (
                    f"{profile_name:9} {seats:5} {','.join(row['bars']) or '-':9} {n:4d} "
                    f"{seed:4d}  {row['predicted_median_point_um']:5.1f} / "
                    f"{row['actual_median_point_um']:5.1f}, {row['predicted_worst_point_um']:5.1f}"
                    f" / {row['actual_worst_point_um']:5.1f}  {np.median(ratios):9.2f}  "
                    f"{np.mean(ratios <= 2):5.2f}"
                )
                if "length_z" in row:
                    z = np.array(row["length_z"])
                    line += (
                        f"  {row['predicted_worst_length_um']:6.1f} / "
                        f"{row['actual_worst_length_um']:6.1f}  {np.mean(z <= 2):5.2f}"
                    )
                else:
                    line += "  scale held: lengths not calibrated"
                print(line, flush=True)
    summary = summarise(rows)
    print(
        f"{summary['sessions']} sessions, {summary['test_points']} test points: median actual/"
        f"predicted {summary['median_point_ratio']:.2f}, 2 sigma covers "
        f"{100 * summary['point_coverage_2sigma']:.1f} %; {summary['bars']} bars: median "
        f"|error|/sigma {summary['median_length_z']:.2f}, 2 sigma covers "
        f"{100 * summary['length_coverage_2sigma']:.1f} %"
    )
    timing = [] if args.quick else time_updates("table1") + time_updates("portable")
    for t in timing:
        print(f"prediction update, {t['profile']}, {t['poses']} poses: {t['update_ms']:.1f} ms")
    out = Path(__file__).parent / "results" / "volumetric.json"
    sessions = ",\n  ".join(json.dumps(row) for row in rows)  # one line per session
    head = json.dumps({"summary": summary, "timing": timing}, indent=1)[:-2]
    out.write_text(f'{head},\n "sessions": [\n  {sessions}\n ]\n}}\n')
    print(f"saved {out}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
