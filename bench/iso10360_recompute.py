"""Recompute a reverification's ISO 10360-12 figures from the probed points of its report.json,
from the definitions in docs/iso10360.md alone (no armcal code: scipy's least squares for the
spheres, every support set of up to four centres for the smallest enclosing sphere), and print
each next to armcal's.

    python bench/iso10360_recompute.py REPORT.json
"""

from __future__ import annotations

import itertools
import json
import sys

import numpy as np
from scipy.optimize import least_squares


def sphere(points: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Least-squares sphere: centre, radius, radial residuals."""
    start = np.r_[points.mean(axis=0), np.linalg.norm(points - points.mean(axis=0), axis=1).mean()]
    start[2] -= start[3]  # the points are on an upper hemisphere: the centre is below them
    x = least_squares(
        lambda v: np.linalg.norm(points - v[:3], axis=1) - v[3], start, xtol=1e-14, ftol=1e-14
    ).x
    return x[:3], float(x[3]), np.linalg.norm(points - x[:3], axis=1) - x[3]


def through(support: tuple[np.ndarray, ...]) -> tuple[np.ndarray, float]:
    """The smallest sphere with every support point on its surface."""
    a = support[0]
    if len(support) == 1:
        return a, 0.0
    edges = np.array([b - a for b in support[1:]])
    t = np.linalg.lstsq(edges @ edges.T, 0.5 * (edges**2).sum(axis=1), rcond=None)[0]
    centre = a + t @ edges
    return centre, float(np.linalg.norm(a - centre))


def enclosing_diameter(points: np.ndarray) -> float:
    best = np.inf
    for k in (1, 2, 3, 4):
        for support in itertools.combinations(points, k):
            c, r = through(support)
            if r < best and np.all(np.linalg.norm(points - c, axis=1) <= r * (1 + 1e-9) + 1e-12):
                best = r
    return 2.0 * best


def recompute(report: dict) -> dict[str, float]:
    spec = report["specification"]
    points = report["points"]

    def centres(test: str, group: str) -> np.ndarray:
        return np.array(
            [p["ball_centre_mm"] for p in points if p["test"] == test and p["group"] == group]
        )

    size, form = [], []
    for group in dict.fromkeys(p["group"] for p in points if p["test"] == "size"):
        _, radius, residuals = sphere(centres("size", group))
        size.append(2 * radius - spec["probe_diameter_mm"] - spec["sphere"]["diameter_mm"])
        form.append(residuals.max() - residuals.min())
    groups = dict.fromkeys(p["group"] for p in points if p["test"] == "ldia")
    art = np.array([sphere(centres("ldia", g))[0] for g in groups])
    standard = spec["standard"]
    certified = next(iter(standard["lengths_mm"].values())) * (
        1 + standard["expansion_per_k"] * (spec["temperature_c"] - 20.0)
    )
    ends: dict[tuple, dict] = {}
    for p in points:
        if p["test"] == "length":
            ends.setdefault((p["group"], p["index"]), {})[p["end"]] = np.array(p["ball_centre_mm"])
    errors = [np.linalg.norm(e["b"] - e["a"]) - certified for e in ends.values()]
    return {
        "p_size": 1000 * max(size, key=abs),
        "p_form": 1000 * max(form),
        "l_dia": 1000 * enclosing_diameter(art),
        "e_uni": 1000 * max(errors, key=abs),
    }


def main(path: str) -> int:
    with open(path) as f:
        report = json.load(f)
    mine = recompute(report)
    worst = 0.0
    for figure in report["figures"]:
        ours = mine[figure["key"]]
        worst = max(worst, abs(ours - figure["value_um"]))
        print(
            f"{figure['name']:<7} armcal {figure['value_um']:+9.3f} um  recomputed {ours:+9.3f} um"
        )
    print(f"largest difference {worst:.4f} um")
    return 0 if worst <= 0.1 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
