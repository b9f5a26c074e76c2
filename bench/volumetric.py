"""Are armcal's printed accuracy figures upper bounds? A coverage bench over many simulated arms.

Each arm is a seeded true arm of a shipped profile, captured in 2 to 5 seats (with a 300 mm bar
between the first two seats, or without), 30 to 120 poses per seat (encoder noise 0.0005 deg,
quantised to 2^20 counts, seating 2 um), identified by least squares from nominal (``lm``: the
default ``mcso+lm`` ends in the same least-squares fit; the swarm only finds its basin, and
from nominal ``lm`` reaches it on these arms). The truth, against the printed bounds:

- at the prediction's own test points: noise-free poses of the true arm (the prediction's wrist
  orientations) computed with the fitted parameters;
- at independent points: 12 points spread by farthest-point sampling over a cloud of the TRUE
  arm's tips (a seed per arm, so other points than the prediction's), reached by the true arm
  with the wrist grid, judged the same way, and bounded by the same method at those points.

Per point: twice the rms deviation of the tips from their mean, and F = mean(E) + 3 std(E),
each against its bound; per bar between two points (arms with a bar), |length error| against
its bound. Coverage: the share of points (bars) where truth <= bound. Sharpness: the median of
truth / bound (an exact Gaussian 95 % bound gives about 0.34). Also the volume claim: the share
of arms whose worst truth at the independent points is within the printed worst.

Then the error split (``--split``): on the arms whose truth exceeded a bound, how much of the
error each cause makes (see docs/volumetric.md).

    nice .venv/bin/python bench/volumetric.py [--arms 24] [--split]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from armcal.base.blas import limit_blas_threads
from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.kinematics import tip_points
from armcal.calib.leastsq import fit_least_squares
from armcal.calib.parameters import NAMES
from armcal.calib.profile import load_profile
from armcal.calib.residuals import LengthReference, ResidualModel
from armcal.calib.volumetric import (
    TestPoints,
    fit_errors,
)
from armcal.sim_fixtures.arm import simulate_capture
from armcal.sim_fixtures.truth import judge_at_test_points, point_errors, reach_poses

PROFILES = Path(__file__).resolve().parents[1] / "calib" / "profiles"
BAR_MM = 300.0
SEATS = ("A", "B", "C", "D", "V1")
POSES = (30, 40, 60, 80, 120)
INDEPENDENT_POINTS = 12


def arm_config(i: int) -> dict:
    """The i-th arm: profile, seats, bar, poses per seat, seed (every combination turns up)."""
    return {
        "profile": ("table1", "portable")[i % 2],
        "seats": list(SEATS[: 2 + (i // 2) % 4]),
        "bar": i % 3 != 2,
        "poses": POSES[(i // 3) % len(POSES)],
        "seed": 101 + i,
    }


def compare(pred, actual) -> dict:
    """Truth / bound per point (2 rms, F) and per bar, the points the truth reached."""
    ok = np.isfinite(actual.rms_um)
    out = {
        "point": (actual.rms_um * 2 / pred.point.total)[ok],
        "f": (actual.f_um / pred.point_f.total)[ok],
    }
    if pred.length is not None:
        good = ok[pred.bars].all(axis=1)
        out["bar"] = (np.abs(actual.length_error_um) / pred.length.total)[good]
    out["worst"] = max(
        2 * np.nanmax(actual.rms_um),
        np.nanmax(np.abs(actual.length_error_um)) if pred.length else 0.0,
    )
    return out


def run_arm(cfg: dict) -> dict:
    profile = load_profile(PROFILES / f"{cfg['profile']}.toml")
    seats = cfg["seats"]
    bars = {(seats[0], seats[1]): BAR_MM} if cfg["bar"] else {}
    sim = simulate_capture(
        profile, seats=seats, n_per_seat=cfg["poses"], seed=cfg["seed"], lengths_mm=bars
    )
    refs = tuple(LengthReference(a, b, sim.lengths_mm[(a, b)]) for a, b in bars)
    result = identify(
        sim.data, profile, lengths=refs, settings=IdentifySettings(algorithm="lm", seed=cfg["seed"])
    )
    x, pred = result.parameters, result.accuracy
    own = compare(pred, judge_at_test_points(profile, sim.truth, x))
    poses = reach_poses(sim.truth, INDEPENDENT_POINTS, 7000 + cfg["seed"])
    free = np.array([NAMES.index(n) for n in result.free])
    points = TestPoints.at(profile, x, free, scale_held=not refs, poses=poses)
    errors = fit_errors(profile, x, sim.data, refs, free)
    ind_pred = points.predict(errors)
    ind_actual = point_errors(x, poses.readings_deg, poses.point_index, poses.points_mm)
    ind = compare(ind_pred, ind_actual)
    true_noise = tip_points(sim.truth, sim.data.readings_deg)[0] - np.array(
        [sim.seat_points_mm[s] for s in sim.data.seats]
    )
    return {
        **cfg,
        "held": result.held,
        "biased_by": pred.biased_by,
        "noise_est_um": 1000 * pred.noise_mm,
        "noise_true_um": 1000 * float(np.sqrt(np.mean(true_noise**2))),
        "printed_worst_um": max(pred.worst_point_um, pred.worst_length_um or 0.0),
        "own": {k: np.round(v, 4).tolist() for k, v in own.items()},
        "independent": {k: np.round(v, 4).tolist() for k, v in ind.items()},
        "_sim": sim,
        "_result": result,
        "_refs": refs,
    }


def split(row: dict) -> dict:
    """Each cause's share of the truth's error at the test points (rms over points of 2 rms).

    held: refit with the held parameters at their true values; solver: refit from the truth;
    model error: the simulator's model is armcal's (zero by construction, checked by a fit of
    noise-free poses); noise estimate: the bound with the true tip noise instead of the estimate.
    """
    profile = load_profile(PROFILES / f"{row['profile']}.toml")
    sim, result, refs = row["_sim"], row["_result"], row["_refs"]
    free = np.array([NAMES.index(n) for n in result.free])

    def err(x):
        a = judge_at_test_points(profile, sim.truth, x)
        return float(np.sqrt(np.nanmean((2 * a.rms_um) ** 2)))

    def refit(base, start):
        model = ResidualModel(sim.data, refs, base=base.copy(), free=free)
        return model.full(fit_least_squares(model, start[free]).x)[0]

    total = err(result.parameters)
    held_true = profile.nominal.copy()
    held_true[[i for i in range(27) if i not in free]] = sim.truth[
        [i for i in range(27) if i not in free]
    ]
    no_held = err(refit(held_true, result.parameters))
    from_truth = err(
        refit(profile.nominal, np.where(np.isin(np.arange(27), free), sim.truth, profile.nominal))
    )
    errors = fit_errors(
        profile, result.parameters, sim.data, refs, free, noise_mm=row["noise_true_um"] / 1000
    )
    tp = TestPoints.at(profile, result.parameters, free, scale_held=not refs)
    with_true_noise = tp.predict(errors)
    return {
        "total_um": total,
        "without_held_bias_um": no_held,
        "solver_from_truth_um": from_truth,
        "noise_est_over_true": row["noise_est_um"] / row["noise_true_um"],
        "bound_est_over_true_noise": result.accuracy.worst_point_um
        / with_true_noise.worst_point_um,
    }


def pooled(rows: list[dict], where: str, key: str) -> np.ndarray:
    return np.concatenate([np.asarray(r[where].get(key, []), dtype=float) for r in rows])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--arms", type=int, default=24)
    parser.add_argument("--split", action="store_true", help="split the error on failing arms")
    args = parser.parse_args()
    rows = []
    print(
        f"{'#':>2} {'arm':8} {'seats':5} {'bar':3} {'n':>3}  noise est/true um  "
        "own: point F bar cover, max t/b   indep: point F bar cover, max t/b"
    )
    for i in range(args.arms):
        row = run_arm(arm_config(i))
        rows.append(row)
        parts = []
        for where in ("own", "independent"):
            r = row[where]
            cov = [
                np.mean(np.asarray(r[k]) <= 1) if len(r.get(k, [])) else np.nan
                for k in ("point", "f", "bar")
            ]
            worst = max(max(r[k]) for k in ("point", "f", "bar") if len(r.get(k, [])))
            parts.append(" ".join(f"{c:4.2f}" for c in cov) + f"  {worst:5.2f}")
        print(
            f"{i:2d} {row['profile']:8} {''.join(row['seats'])[:5]:5} "
            f"{'yes' if row['bar'] else 'no':3} "
            f"{row['poses']:3d}  {row['noise_est_um']:5.2f} / {row['noise_true_um']:5.2f}     "
            f"{parts[0]}      {parts[1]}",
            flush=True,
        )
    summary = {}
    for where in ("own", "independent"):
        for key in ("point", "f", "bar"):
            v = pooled(rows, where, key)
            summary[f"{where}_{key}"] = {
                "n": len(v),
                "coverage": float(np.mean(v <= 1)),
                "sharpness": float(np.median(v)),
            }
    volume = np.mean([r["independent"]["worst"] <= r["printed_worst_um"] for r in rows])
    summary["volume_claim_arms"] = float(volume)
    print(f"\n{len(rows)} arms; coverage (truth <= bound) and sharpness (median truth/bound):")
    for k, v in summary.items():
        if isinstance(v, dict):
            print(
                f"  {k:18} {v['n']:5d}  coverage {100 * v['coverage']:5.1f} %  "
                f"sharpness {v['sharpness']:.2f}"
            )
    print(
        f"  worst truth at the independent points within the printed worst: "
        f"{100 * volume:.0f} % of arms"
    )
    splits = []
    if args.split:
        print("\nerror split, at the test points (2 rms, rms over points, um):")
        for i, row in enumerate(rows):
            if (
                max(max(row["own"][k]) for k in ("point", "f")) <= 1
                and max(row["own"].get("bar", [0])) <= 1
            ):
                continue
            s = split(row) | {"arm": i}
            splits.append(s)
            print(
                f"  arm {i:2d}: total {s['total_um']:6.2f}, held at truth "
                f"{s['without_held_bias_um']:6.2f}, solver from truth "
                f"{s['solver_from_truth_um']:6.2f}; noise est/true "
                f"{s['noise_est_over_true']:.2f}, bound est/true-noise "
                f"{s['bound_est_over_true_noise']:.2f}",
                flush=True,
            )
    out = Path(__file__).parent / "results" / "volumetric.json"
    clean = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
    arms = ",\n  ".join(json.dumps(row) for row in clean)
    head = json.dumps({"summary": summary, "split": splits}, indent=1)[:-2]
    out.write_text(f'{head},\n "arms": [\n  {arms}\n ]\n}}\n')
    print(f"saved {out}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
