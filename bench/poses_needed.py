"""How good is the guided capture's range of poses needed (issue 23)?

Over ``--seeds`` simulated arms of the README's main job (4 seats, bars A-B and C-B of 300 mm,
``--target-um`` 8, 20 poses per seat at the least), the poses are fed to the guide's forecast
(:class:`LiveForecast`) in two orders (``--first``): 20 poses in each seat, seat by seat, then
the seats in turn (a guided capture's order: seat D is still to come at 60 poses), and the
seats in turn from the start (0). At each checkpoint (60, 100, 150 poses) the range the guide
keeps (:func:`armcal.calib.forecast.poses_needed`: at least the plan's poses, about
N (predicted / target)^2 by 1/sqrt(N)) is set against the poses actually needed: the first
count at which the forecast beat the target (``Guide._reached``). Prints each seed's figures
and, per order and checkpoint, the median and range of about / needed and least / needed, and
in how many seeds the needed count lay within the range.

    .venv/bin/python bench/poses_needed.py [--seeds 5] [--target-um 8] [--max-poses 800]
        [--first 20,0]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics

import numpy as np

from armcal import api
from armcal.acquisition.guidance import worst_um
from armcal.base.blas import limit_blas_threads
from armcal.base.errors import IdentificationError
from armcal.calib.forecast import LiveForecast, PosesNeeded, poses_needed
from armcal.calib.posedata import PoseData
from armcal.sim_fixtures.arm import simulate_capture

SEATS = ["A", "B", "C", "D"]
LEAST = 20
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
    estimates: dict[int, PosesNeeded] = {}
    needed = None
    start = 12 if first >= 12 else 4 * 12  # the fit's least: 12 poses in every seat so far
    for n in range(start, len(order) + 1, STEP):
        keep = order[:n]
        try:
            forecast = live(PoseData(sim.data.readings_deg[keep], sim.data.seats[keep]))
        except IdentificationError:  # a new seat with fewer than 12 poses: no forecast yet
            continue
        worst = worst_um(forecast.prediction)
        for checkpoint in CHECKPOINTS:
            if checkpoint <= n < checkpoint + STEP:  # the guide's range, as Guide._needs
                seats, counts = np.unique(sim.data.seats[keep], return_counts=True)
                counts_by_seat = dict(zip(seats.tolist(), counts.tolist(), strict=True))
                estimates[checkpoint] = poses_needed(
                    worst, target_um, counts_by_seat, tuple(SEATS), LEAST
                )
        if needed is None and worst < target_um:
            needed = n
        if needed is not None and len(estimates) == len(CHECKPOINTS):
            break
    return {"seed": seed, "needed": needed, "estimates": estimates}


def summarise(rows: list[dict]) -> dict:
    """Per checkpoint: about / needed and least / needed (median, range), needed within."""
    summary = {}
    for checkpoint in CHECKPOINTS:
        pairs = [
            (r["estimates"][checkpoint], r["needed"])
            for r in rows
            if r["needed"] is not None and checkpoint in r["estimates"]
        ]
        if not pairs:
            continue
        about = [e.about / needed for e, needed in pairs]
        least = [e.least / needed for e, needed in pairs]
        summary[checkpoint] = {
            "seeds": len(pairs),
            "about_median": statistics.median(about),
            "about_range": [min(about), max(about)],
            "least_median": statistics.median(least),
            "least_range": [min(least), max(least)],
            "within": sum(e.least <= needed <= e.about for e, needed in pairs),
            "missing": sorted({s for e, _ in pairs for s in e.missing}),
        }
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--target-um", type=float, default=8.0)
    parser.add_argument("--max-poses", type=int, default=800)
    parser.add_argument(
        "--first",
        default="20,0",
        help="orders: poses per seat taken seat by seat before the seats alternate (0: "
        "alternate from the start), comma-separated",
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    limit_blas_threads(1)
    print(f"poses in {SEATS} with bars {list(LENGTHS)}, target {args.target_um:g} um")
    report = {}
    for first in (int(f) for f in args.first.split(",")):
        order = f"{first} poses seat by seat, then in turn" if first else "seats in turn"
        print(f"-- {order}")
        rows = [one_seed(seed, args.target_um, args.max_poses, first) for seed in range(args.seeds)]
        for row in rows:
            said = ", ".join(
                f"at {c}: {e.least} to about {e.about}" + (f" ({','.join(e.missing)} to come)"
                if e.missing else "")
                for c, e in sorted(row["estimates"].items())
            )  # fmt: skip
            print(f"seed {row['seed']}: needed {row['needed']} poses; {said}")
        summary = summarise(rows)
        for checkpoint, s in summary.items():
            to_come = f", {','.join(s['missing'])} to come" if s["missing"] else ""
            print(
                f"at {checkpoint} poses over {s['seeds']} seeds{to_come}: about / needed median "
                f"{s['about_median']:.2f} ({s['about_range'][0]:.2f}-{s['about_range'][1]:.2f}), "
                f"least / needed median {s['least_median']:.2f}; needed within the range in "
                f"{s['within']} of {s['seeds']}"
            )
        report[order] = {
            "rows": [r | {"estimates": {c: vars(e) for c, e in r["estimates"].items()}}
                     for r in rows],
            "summary": summary,
        }  # fmt: skip
    if args.json:
        print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
