"""Identification accuracy and speed on simulated arms whose truth is known.

For each data set (arm, seats, bar, poses per seat; encoder noise 0.0005 deg, seating 2 um) and
each algorithm, the written parameters are judged on a fresh capture of the same arm (200 poses
per seat, never seen by the fit), as the paper judges its result by repeating the experiment:

- ``F/floor``: F of the identified parameters over F of the true ones on those poses;
- ``nominal/F``: the improvement over the nominal parameters (the paper's 2.3626/0.0846 = 28);
- ``err len`` / ``err ang``: largest error of the identified lengths (mm) and angles (deg)
  against the truth as the identified set can express it: with some parameters held at nominal,
  their partners absorb them (lz takes d6's deviation, a3 the scale when a2 holds it), so the
  reference is the least-squares fit of the same free set to noise-free poses of the true arm;
  ``|z| med`` is the median of error / reported std over the identified parameters;
- ``bar um``: distance between the two seats' mean tips on the fresh capture, minus the truth;
- ``time``: wall time of the whole identification (split, identifiability, fit, refit).

Also a paper-scale mCSO run: 100 chickens, 5000 iterations, 100 poses, the real objective.

    .venv/bin/python bench/identify.py [--quick] [--algos lm,mcso+lm,mcso,cso]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from armcal.base.blas import limit_blas_threads
from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.leastsq import fit_least_squares
from armcal.calib.objective import objective, objective_and_means
from armcal.calib.parameters import IS_ANGLE, NAMES
from armcal.calib.profile import load_profile
from armcal.calib.residuals import LengthReference, ResidualModel
from armcal.calib.swarm import SwarmSettings, minimize_swarm
from armcal.sim_fixtures.arm import NO_NOISE, simulate_capture

PROFILES = Path(__file__).resolve().parents[1] / "calib" / "profiles"
#: (profile, seats, bar A-B length mm or None, poses per seat, seed)
DATA_SETS = [
    ("table1", ["A"], None, 100, 1),
    ("table1", ["A"], None, 150, 2),
    ("table1", ["A", "B", "C"], None, 60, 3),
    ("table1", ["A", "B"], 300.0, 100, 4),
    ("table1", ["A", "B", "C"], 300.0, 80, 5),
    ("portable", ["A"], None, 120, 6),
    ("portable", ["A", "B"], 300.0, 100, 7),
]


def run_case(profile_name, seats, bar_mm, n, seed, algo, iterations):
    profile = load_profile(PROFILES / f"{profile_name}.toml")
    lengths_mm = {("A", "B"): bar_mm} if bar_mm else {}
    sim = simulate_capture(profile, seats=seats, n_per_seat=n, seed=seed, lengths_mm=lengths_mm)
    fresh = simulate_capture(
        profile,
        seats=seats,
        n_per_seat=200,
        seed=seed + 1000,
        lengths_mm=lengths_mm,
        truth=sim.truth,
    )
    refs = (LengthReference("A", "B", bar_mm),) if bar_mm else ()
    settings = IdentifySettings(
        algorithm=algo, seed=seed, swarm=SwarmSettings(iterations=iterations)
    )
    t0 = time.perf_counter()
    result = identify(sim.data, profile, lengths=refs, settings=settings)
    wall = time.perf_counter() - t0
    x = result.parameters
    f_true, f_nom, f_id = objective(np.array([sim.truth, profile.nominal, x]), fresh.data)
    free = [NAMES.index(name) for name in result.free]
    err = x - expressible_truth(profile, sim.truth, seats, lengths_mm, refs, np.array(free))
    lengths_free = [i for i in free if not IS_ANGLE[i]]
    angles_free = [i for i in free if IS_ANGLE[i]]
    z = [abs(err[i]) / result.precision.std[NAMES[i]] for i in free]
    row = {
        "profile": profile_name,
        "seats": "".join(seats),
        "bar_mm": bar_mm,
        "poses_per_seat": n,
        "algo": algo,
        "F_over_floor": float(f_id / f_true),
        "nominal_over_F": float(f_nom / f_id),
        "floor_mm": float(f_true),
        "max_err_length_mm": float(np.abs(err[lengths_free]).max()),
        "max_err_angle_deg": float(np.abs(err[angles_free]).max()),
        "median_abs_z": float(np.median(z)),
        "held": result.held,
        "time_s": wall,
    }
    if bar_mm:
        means = objective_and_means(x, fresh.data)[1][0]
        row["bar_error_um"] = float((np.linalg.norm(means[0] - means[1]) - bar_mm) * 1000)
    return row


def expressible_truth(profile, truth, seats, lengths_mm, refs, free) -> np.ndarray:
    """The truth as the free set can express it, the rest held at nominal (see docstring)."""
    clean = simulate_capture(
        profile,
        seats=seats,
        n_per_seat=300,
        seed=4242,
        lengths_mm=lengths_mm,
        noise=NO_NOISE,
        truth=truth,
    )
    model = ResidualModel(clean.data, refs, base=profile.nominal.copy(), free=free)
    return model.full(fit_least_squares(model, truth[free]).x)[0]


def paper_scale_mcso() -> dict:
    """100 chickens x 5000 iterations on 100 poses of the Table 1 arm, the real objective."""
    profile = load_profile()
    sim = simulate_capture(profile, seats=["A"], n_per_seat=100, seed=11)
    t0 = time.perf_counter()
    res = minimize_swarm(
        lambda x: objective(x, sim.data),
        profile.lower,
        profile.upper,
        x0=profile.nominal,
        algorithm="mcso",
        seed=1,
    )
    return {
        "time_s": time.perf_counter() - t0,
        "iterations": res.nit,
        "F_before_mm": float(res.history[0]),
        "F_after_mm": res.fun,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--algos", default="lm,mcso+lm,mcso,cso")
    parser.add_argument("--iterations", type=int, default=5000, help="swarm iterations")
    parser.add_argument("--quick", action="store_true", help="first three data sets only")
    args = parser.parse_args()
    rows = []
    header = (
        f"{'arm':9} {'seats':5} {'bar':>5} {'n':>4} {'algo':8} {'F/floor':>8} "
        f"{'nominal/F':>9} {'err len':>8} {'err ang':>8} {'|z| med':>7} {'bar um':>7} "
        f"{'time s':>7}"
    )
    print(header)
    for case in DATA_SETS[:3] if args.quick else DATA_SETS:
        for algo in args.algos.split(","):
            row = run_case(*case, algo, args.iterations)
            rows.append(row)
            bar = f"{row['bar_error_um']:7.2f}" if "bar_error_um" in row else f"{'-':>7}"
            print(
                f"{row['profile']:9} {row['seats']:5} {row['bar_mm'] or '-':>5} "
                f"{row['poses_per_seat']:4d} {algo:8} {row['F_over_floor']:8.3f} "
                f"{row['nominal_over_F']:9.1f} {row['max_err_length_mm']:8.4f} "
                f"{row['max_err_angle_deg']:8.4f} {row['median_abs_z']:7.2f} {bar} "
                f"{row['time_s']:7.2f}",
                flush=True,
            )
    paper = paper_scale_mcso()
    print(
        f"paper-scale mCSO (100 chickens, {paper['iterations']} iterations, 100 poses, all 27 "
        f"free): {paper['time_s']:.2f} s, F {paper['F_before_mm']:.3f} -> "
        f"{paper['F_after_mm']:.4f} mm"
    )
    out = Path(__file__).parent / "results" / "identify.json"
    out.write_text(json.dumps({"rows": rows, "paper_scale_mcso": paper}, indent=2) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
