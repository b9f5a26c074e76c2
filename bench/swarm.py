"""Benchmark of armcal.calib.swarm: the optimiser's own cost per iteration, and CSO against mCSO
with each of the paper's ambiguities switched, on standard functions in D = 27.

Every problem is posed the way the arm's is: in caller units with a box [c - h, c + h] whose
centre c (the "nominal", also x0) is far from 0 and whose half widths h differ (1 to 20 units,
like Table 2's), and an optimum c + h * o near, but not at, the nominal. So "centred" and "raw"
coordinates really differ, as they do for the arm (a2 = 395 mm in a 20 mm box).

    .venv/bin/python bench/swarm.py [--seeds 5] [--iterations 5000] [--quick]
        [--arm sim_fixtures/data/table1_A60.csv ...] [--profile PROFILE.toml]

``--arm`` adds the real objective on a pose file (nominal and bounds from the profile).

Prints a table and writes bench/results/swarm.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from armcal.base.blas import limit_blas_threads
from armcal.calib.swarm import SwarmSettings, minimize_swarm

D = 27
RESULTS = Path(__file__).parent / "results" / "swarm.json"
#: The lead's batched arm objective on 100 poses, per call (for the paper-scale estimate).
ARM_OBJECTIVE_S = 0.2e-3

VARIANTS: dict[str, dict] = {
    "default": {},
    "fl [0.5, 0.9]": {"fl_range": (0.5, 0.9)},
    "centred coords": {"coordinates": "centred"},
    "raw coords": {"coordinates": "raw"},
    "personal best": {"memory": "personal_best"},
    "current": {"memory": "current"},
    "c2 raw": {"c2": "raw"},
    "c2 raw, cap 50": {"c2": "raw", "max_exponent": 50.0},
    # The same problem with F in other units (x 1000, as mm -> um); F is reported back in the
    # original units. Only the raw C2 should notice.
    "F x 1e3": {"f_scale": 1e3},
    "c2 raw, F x 1e3": {"c2": "raw", "f_scale": 1e3},
}


def _problems() -> dict[str, tuple[Callable[[np.ndarray], np.ndarray], np.ndarray]]:
    """name -> (g(u) on normalised u = (x - c) / h - o, with o the optimum in u)."""
    rng = np.random.default_rng(12345)
    q, _ = np.linalg.qr(rng.standard_normal((D, D)))
    # Eigenvalues 1 .. 1e-6 plus three nearly flat directions, as the arm's scaled Hessian has.
    lam = np.concatenate([np.logspace(0, -6, D - 3), [1e-10, 1e-11, 1e-12]])
    h_mat = (q * lam) @ q.T
    o_far = rng.uniform(-0.5, 0.5, D)
    o_near = rng.normal(0.0, 0.03, D)  # the arm: truth within a few % of the box from nominal

    def sphere(u: np.ndarray) -> np.ndarray:
        return (u**2).sum(axis=1)

    def rosenbrock(u: np.ndarray) -> np.ndarray:
        y = u + 1.0
        return (100.0 * (y[:, 1:] - y[:, :-1] ** 2) ** 2 + (1.0 - y[:, :-1]) ** 2).sum(axis=1)

    def rastrigin(u: np.ndarray) -> np.ndarray:
        y = 5.12 * u
        return 10.0 * D + (y**2 - 10.0 * np.cos(2.0 * np.pi * y)).sum(axis=1)

    def quadratic(u: np.ndarray) -> np.ndarray:
        return np.einsum("pi,ij,pj->p", u, h_mat, u)

    return {
        "sphere": (sphere, o_far),
        "rosenbrock": (rosenbrock, 0.5 * o_far),
        "rastrigin": (rastrigin, o_far),
        "ill-cond quad (near)": (quadratic, o_near),
        "ill-cond quad (far)": (quadratic, o_far),
    }


def _units(seed: int = 99) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-400.0, 400.0, D), rng.choice([1.0, 5.0, 10.0, 20.0], D)


def _it99(history: np.ndarray) -> int:
    """First iteration whose best F is within 1 % of the run's total improvement."""
    target = history[-1] + 0.01 * (history[0] - history[-1])
    return int(np.argmax(history <= target))


def overhead(algorithm: str, iterations: int, repeats: int = 3) -> float:
    """Seconds per iteration of the optimiser itself (a trivial objective), best of repeats."""
    zero = np.zeros(100)
    best = np.inf
    for r in range(repeats):
        t = time.perf_counter()
        minimize_swarm(
            lambda x: zero,
            -np.ones(D),
            np.ones(D),
            algorithm=algorithm,
            settings=SwarmSettings(iterations=iterations),
            seed=r,
        )
        best = min(best, time.perf_counter() - t)
    return best / iterations


Problem = tuple[Callable[[np.ndarray], np.ndarray], np.ndarray, np.ndarray, np.ndarray]


def synthetic_problems() -> dict[str, Problem]:
    """name -> (objective in caller units, lower, upper, x0 = the nominal box centre)."""
    c, h = _units()
    out = {}
    for name, (g, o) in _problems().items():

        def objective(x: np.ndarray, g=g, o=o) -> np.ndarray:
            return g((x - c) / h - o)

        out[name] = (objective, c - h, c + h, c)
    return out


def arm_problem(poses: str, profile: str | None) -> Problem:
    """The real objective on a pose file (needs the lead's armcal.calib.objective, posefile,
    profile)."""
    from armcal.calib.objective import objective
    from armcal.calib.posefile import read_poses
    from armcal.calib.profile import load_profile

    data, prof = read_poses(poses), load_profile(profile)
    return (lambda x: objective(x, data)), prof.lower, prof.upper, prof.nominal


def run_variants(problem: Problem, seeds: int, iters: int) -> list[dict]:
    """Every variant and both algorithms on one problem, ``seeds`` runs each."""
    objective, lower, upper, x0 = problem
    f_nominal = float(objective(x0[None])[0])
    rows = []
    for vname, variant in VARIANTS.items():
        change = dict(variant)
        k = change.pop("f_scale", 1.0)
        settings = replace(SwarmSettings(iterations=iters), **change)
        row = {"variant": vname, "f_nominal": f_nominal}
        for alg in ("cso", "mcso"):
            t = time.perf_counter()
            runs = [
                minimize_swarm(
                    lambda x, k=k: k * objective(x),
                    lower,
                    upper,
                    x0=x0,
                    algorithm=alg,
                    settings=settings,
                    seed=s,
                )
                for s in range(seeds)
            ]
            row[f"{alg}_s_per_run"] = (time.perf_counter() - t) / seeds
            row[alg] = [r.fun / k for r in runs]
            row[f"{alg}_it99"] = [_it99(r.history) for r in runs]
        rows.append(row)
    return rows


def markdown_table(rows: list[dict]) -> str:
    """Variants down, problems across; each cell is the median F(nominal) / F, "cso / mcso"."""
    problems = list(dict.fromkeys(r["problem"] for r in rows))
    cell = {}
    for r in rows:
        ratios = [r["f_nominal"] / float(np.median(r[alg])) for alg in ("cso", "mcso")]
        cell[r["variant"], r["problem"]] = " / ".join(f"{x:.3g}" for x in ratios)
    lines = ["| variant | " + " | ".join(problems) + " |", "|---" * (len(problems) + 1) + "|"]
    for v in VARIANTS:
        lines.append(f"| {v} | " + " | ".join(cell[v, p] for p in problems) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--iterations", type=int, default=5000)
    ap.add_argument("--quick", action="store_true", help="2 seeds, 500 iterations")
    ap.add_argument(
        "--arm",
        action="append",
        default=[],
        metavar="POSES.csv",
        help="also run on the arm objective of this pose file (repeatable)",
    )
    ap.add_argument("--profile", help="arm profile for --arm (default: the packaged Table 1 arm)")
    args = ap.parse_args()
    seeds, iters = (2, 500) if args.quick else (args.seeds, args.iterations)

    minimize_swarm(
        lambda x: np.zeros(len(x)),
        -np.ones(2),
        np.ones(2),
        settings=SwarmSettings(iterations=2, n_chickens=5),
    )  # JIT warm-up
    per_it = {a: overhead(a, 5000) for a in ("cso", "mcso")}
    print(
        f"optimiser overhead per iteration (P=100, D=27): "
        f"cso {per_it['cso'] * 1e6:.1f} us, mcso {per_it['mcso'] * 1e6:.1f} us"
    )
    paper = 5000 * (per_it["mcso"] + ARM_OBJECTIVE_S)
    print(
        f"paper-scale mCSO (5000 iterations) with a {ARM_OBJECTIVE_S * 1e3:.1f} ms objective: "
        f"about {paper:.2f} s\n"
    )

    problems = synthetic_problems()
    for poses in args.arm:
        problems[f"arm {Path(poses).stem}"] = arm_problem(poses, args.profile)
    rows = []
    for pname, problem in problems.items():
        rows += [{"problem": pname} | r for r in run_variants(problem, seeds, iters)]

    print(
        f"median over {seeds} seeds, {iters} iterations. ratio = F(nominal) / final F; "
        f"it99 = iteration by which 99 % of the run's improvement was made"
    )
    head = "".join(f"{alg + ' F':>11} {'ratio':>7} {'it99':>5}" for alg in ("cso", "mcso"))
    print(f"{'problem / variant':24}{head}")
    for r in rows:
        if r["variant"] == "default":
            print(f"{r['problem']} (F nominal {r['f_nominal']:.3e})")
        cells = ""
        for alg in ("cso", "mcso"):
            m = float(np.median(r[alg]))
            ratio = r["f_nominal"] / m if m > 0 else np.inf
            cells += f"{m:11.3e} {ratio:7.3g} {int(np.median(r[alg + '_it99'])):5d}"
        print(f"  {r['variant']:22}{cells}")

    print("\nF(nominal) / F, median over seeds, cso / mcso:\n")
    print(markdown_table(rows))
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        json.dumps(
            {
                "machine": platform.platform(),
                "seeds": seeds,
                "iterations": iters,
                "D": D,
                "defaults": asdict(SwarmSettings()),
                "overhead_s_per_iteration": per_it,
                "paper_scale_estimate_s": paper,
                "variants": VARIANTS,
                "rows": rows,
            },
            indent=1,
        )
    )
    print(f"\nwrote {RESULTS}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
