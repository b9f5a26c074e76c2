"""How good is the guided capture's "about N poses would be needed" (issue 23)?

Over ``--seeds`` simulated arms of the README's main job (4 seats, bars A-B and C-B of 300 mm,
``--target-um`` 8), the poses are fed to the guide's forecast (:class:`LiveForecast`) in a
guided capture's order: ``--first`` poses in each seat, seat by seat, then the seats in turn.
At each checkpoint (60, 100, 150 poses) the estimate the guide states when the target looks
out of reach (``Guide._reach``: error falls as 1/sqrt(N), so N * (predicted / target)^2) is
set against the poses actually needed: the first count at which the forecast beat the target
(``Guide._reached``). Prints each seed's figures and, per checkpoint, the median and range of
estimate / needed.

    .venv/bin/python bench/poses_needed.py [--seeds 5] [--target-um 8] [--max-poses 400]
        [--first 20]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics

import numpy as np

from armcal import api
from armcal.acquisition.guidance import LiveForecast, worst_um
from armcal.base.blas import limit_blas_threads
from armcal.base.errors import IdentificationError
from armcal.calib.posedata import PoseData
from armcal.sim_fixtures.arm import simulate_capture

SEATS = ["A", "B", "C", "D"]
LENGTHS = {("A", "B"): 300.0, ("C", "B"): 300.0}
BARS = tuple(api.LengthReference(a, b, mm) for (a, b), mm in LENGTHS.items())
CHECKPOINTS = (60, 100, 150)
#: Poses between two forecasts (the guide forecasts after every pose; the estimate at a
#: checkpoint and the count needed are found to this step).
STEP = 4


def capture_order(seats: np.ndarray, first: int) -> np.ndarray:
    """The poses in a guided capture's order: ``first`` in each seat in turn (0: none), then
    the seats in turn, one pose each."""
    index = np.stack([(seats == s).nonzero()[0] for s in SEATS], axis=1)  # (poses, seats)
    lead = index[:first].T.ravel()
    return np.concatenate([lead, index[first:].ravel()])


def one_seed(seed: int, target_um: float, max_poses: int, first: int) -> dict:
    profile = api.load_profile()
    per_seat = math.ceil(max_poses / len(SEATS))
    sim = simulate_capture(profile, seats=SEATS, n_per_seat=per_seat, seed=seed, lengths_mm=LENGTHS)
    order = capture_order(sim.data.seats, first)
    live = LiveForecast(profile, BARS)
    estimates: dict[int, int] = {}
    needed = None
    start = 12 if first >= 12 else 4 * 12  # the fit's least: 12 poses in every seat so far
    for n in range(start, len(order) + 1, STEP):
        keep = order[:n]
        try:
            forecast = live(PoseData(sim.data.readings_deg[keep], sim.data.seats[keep]))
        except IdentificationError:  # a new seat with fewer than 12 poses: no forecast yet
            continue
        prediction = forecast.prediction
        worst = worst_um(prediction)
        for checkpoint in CHECKPOINTS:
            if checkpoint <= n < checkpoint + STEP:  # the guide's estimate, as Guide._reach
                estimates[checkpoint] = math.ceil(n * (worst / target_um) ** 2)
        if needed is None and worst < target_um:
            needed = n
        if needed is not None and len(estimates) == len(CHECKPOINTS):
            break
    return {"seed": seed, "needed": needed, "estimates": estimates}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--target-um", type=float, default=8.0)
    parser.add_argument("--max-poses", type=int, default=400)
    parser.add_argument(
        "--first",
        type=int,
        default=20,
        help="poses per seat taken seat by seat before the seats alternate (0: alternate)",
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    limit_blas_threads(1)
    order = f"{args.first} poses seat by seat, then in turn" if args.first else "seats in turn"
    print(f"poses in {SEATS} with bars {list(LENGTHS)}, target {args.target_um:g} um; {order}")
    rows = [
        one_seed(seed, args.target_um, args.max_poses, args.first) for seed in range(args.seeds)
    ]
    for row in rows:
        said = ", ".join(f"at {c}: about {e}" for c, e in sorted(row["estimates"].items()))
        print(f"seed {row['seed']}: needed {row['needed']} poses; estimated {said}")
    summary = {}
    for checkpoint in CHECKPOINTS:
        ratios = [
            r["estimates"][checkpoint] / r["needed"]
            for r in rows
            if r["needed"] is not None and checkpoint in r["estimates"]
        ]
        if not ratios:
            continue
        summary[checkpoint] = {
            "median": statistics.median(ratios),
            "low": min(ratios),
            "high": max(ratios),
        }
        s = summary[checkpoint]
        print(
            f"estimate / needed at {checkpoint} poses over {len(ratios)} seeds: median "
            f"{s['median']:.2f}, range {s['low']:.2f}-{s['high']:.2f}"
        )
    if args.json:
        print(json.dumps({"rows": rows, "summary": summary}, indent=2))


if __name__ == "__main__":
    main()
