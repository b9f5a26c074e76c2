"""Behaviour of the swarm optimisers that callers rely on (armcal.calib.swarm)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from armcal.base.errors import ConfigError
from armcal.calib.swarm import SwarmSettings, minimize_swarm

D = 27
LOWER, UPPER = -np.ones(D), np.ones(D)
OPT = 0.3 * np.linspace(-1.0, 1.0, D) + 0.1  # a non-zero optimum inside the box
SHORT = SwarmSettings(iterations=60)


def sphere(x: np.ndarray) -> np.ndarray:
    return ((x - OPT) ** 2).sum(axis=1)


class Recorder:
    """An objective that checks and remembers every swarm it is called with."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower, self.upper = lower, upper
        self.shapes: list[tuple[int, ...]] = []
        self.points: list[np.ndarray] = []
        self.outside = 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        self.shapes.append(x.shape)
        self.points.append(x.copy())
        self.outside += int(((x < self.lower) | (x > self.upper)).sum())
        return ((x - OPT[: x.shape[1]]) ** 2).sum(axis=1)


@pytest.mark.parametrize("algorithm", ["cso", "mcso"])
def test_same_seed_same_result_and_different_seeds_differ(algorithm: str) -> None:
    runs = [
        minimize_swarm(sphere, LOWER, UPPER, algorithm=algorithm, settings=SHORT, seed=s)
        for s in (7, 7, 8)
    ]
    assert np.array_equal(runs[0].x, runs[1].x)
    assert np.array_equal(runs[0].history, runs[1].history)
    assert not np.array_equal(runs[0].history, runs[2].history)


@pytest.mark.parametrize("algorithm", ["cso", "mcso"])
@pytest.mark.parametrize(
    "settings",
    [
        SHORT,
        SwarmSettings(iterations=60, coordinates="raw", memory="current", fl_range=(0.5, 0.9)),
        SwarmSettings(iterations=60, c2="raw", max_exponent=50.0),
    ],
)
def test_every_evaluated_point_inside_box_one_call_per_iteration(
    algorithm: str, settings: SwarmSettings
) -> None:
    # An asymmetric box in caller units, with x0 off-centre and the optimum outside it, so
    # clipping is exercised on every side.
    lower = np.linspace(-3.0, 1.0, D)
    upper = lower + np.linspace(0.5, 400.0, D)
    x0 = lower + 0.9 * (upper - lower)
    rec = Recorder(lower, upper)
    res = minimize_swarm(rec, lower, upper, x0=x0, algorithm=algorithm, settings=settings, seed=1)
    assert rec.outside == 0
    assert rec.shapes == [(settings.n_chickens, D)] * (settings.iterations + 1)
    assert res.nit == settings.iterations
    assert res.nfev == settings.n_chickens * (settings.iterations + 1)
    assert any((pts == res.x).all(axis=1).any() for pts in rec.points)  # x was evaluated


@pytest.mark.parametrize("algorithm", ["cso", "mcso"])
def test_history_non_increasing_and_ends_at_result(algorithm: str) -> None:
    res = minimize_swarm(sphere, LOWER, UPPER, algorithm=algorithm, settings=SHORT, seed=3)
    assert res.history.shape == (SHORT.iterations + 1,)
    assert np.all(np.diff(res.history) <= 0)
    assert res.history[-1] == res.fun
    assert sphere(res.x[None])[0] == res.fun
    assert res.algorithm == algorithm and not res.cancelled


def test_x0_is_in_the_initial_swarm_so_result_never_worse_than_nominal() -> None:
    x0 = OPT + 0.01  # a good nominal point: the random swarm members are all worse
    res = minimize_swarm(sphere, LOWER, UPPER, x0=x0, settings=SwarmSettings(iterations=1), seed=0)
    assert res.history[0] == pytest.approx(sphere(x0[None])[0])
    assert res.fun <= res.history[0]


def test_mcso_reaches_a_shifted_sphere_optimum() -> None:
    d = 5
    opt = OPT[:d]
    res = minimize_swarm(
        lambda x: ((x - opt) ** 2).sum(axis=1),
        -np.ones(d),
        np.ones(d),
        settings=SwarmSettings(iterations=300),
        seed=2,
    )
    nominal = (opt**2).sum()  # F at the default x0, mid-box
    assert res.fun < 1e-2 * nominal
    assert np.abs(res.x - opt).max() < 0.03


def test_mcso_improves_on_nominal_in_27_dimensions() -> None:
    res = minimize_swarm(sphere, LOWER, UPPER, settings=SwarmSettings(iterations=300), seed=2)
    assert res.fun < 0.5 * (OPT**2).sum()


def test_cancel_stops_early_with_best_so_far() -> None:
    stop = threading.Event()

    def objective(x: np.ndarray) -> np.ndarray:
        calls.append(1)
        if len(calls) == 6:  # initial swarm + 5 iterations
            stop.set()
        return sphere(x)

    calls: list[int] = []
    res = minimize_swarm(
        objective, LOWER, UPPER, settings=SwarmSettings(iterations=1000), seed=0, cancel=stop
    )
    assert res.cancelled and res.nit == 5 and "cancelled" in res.message
    assert res.history.shape == (6,)
    assert res.fun == res.history[-1] == sphere(res.x[None])[0]


def test_cancel_accepts_a_callable() -> None:
    res = minimize_swarm(sphere, LOWER, UPPER, settings=SHORT, seed=0, cancel=lambda: True)
    assert res.cancelled and res.nit == 0 and res.history.shape == (1,)


def test_callback_receives_progress() -> None:
    seen: list[tuple[int, float, np.ndarray]] = []
    settings = SwarmSettings(iterations=25, callback_every=10)
    res = minimize_swarm(
        sphere,
        LOWER,
        UPPER,
        settings=settings,
        seed=0,
        callback=lambda it, f, x: seen.append((it, f, x)),
    )
    assert [it for it, _, _ in seen] == [10, 20, 25]
    assert [f for _, f, _ in seen] == [res.history[10], res.history[20], res.history[25]]
    assert np.array_equal(seen[-1][2], res.x)


def test_non_finite_objective_values_never_become_best() -> None:
    def objective(x: np.ndarray) -> np.ndarray:
        f = sphere(x)
        f[x[:, 0] > 0] = np.nan
        return f

    res = minimize_swarm(objective, LOWER, UPPER, settings=SHORT, seed=0)
    assert np.isfinite(res.fun) and res.x[0] <= 0


def test_role_counts_paper_default() -> None:
    assert SwarmSettings().role_counts() == (20, 60, 20)
    assert SwarmSettings(n_chickens=10).role_counts() == (2, 6, 2)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"role_fractions": (0.2, 0.6, 0.3)}, "sum"),
        ({"n_chickens": 4, "role_fractions": (0.1, 0.8, 0.1)}, "at least one"),
        ({"n_chickens": 2}, "n_chickens"),
        ({"regroup_every": 0}, "regroup_every"),
        ({"iterations": 0}, "iterations"),
        ({"fl_range": (0.9, 0.5)}, "fl_range"),
        ({"fl_range": (0.0, float("nan"))}, "fl_range"),
        ({"coordinates": "polar"}, "centred"),
        ({"memory": "greedy"}, "personal_best"),
        ({"c2": "clip"}, "relative"),
        ({"max_exponent": -1.0}, "max_exponent"),
    ],
)
def test_bad_settings_raise_config_error(kwargs: dict, words: str) -> None:
    with pytest.raises(ConfigError, match=words):
        SwarmSettings(**kwargs)


@pytest.mark.parametrize(
    ("call", "words"),
    [
        ({"algorithm": "pso"}, "cso, mcso"),
        ({"lower": np.ones(D)}, "lower < upper"),
        ({"upper": np.ones(D - 1)}, "same length"),
        ({"lower": np.full(D, -np.inf)}, "finite"),
        ({"x0": np.full(D, 2.0)}, "outside"),
        ({"x0": np.zeros(3)}, "shape"),
        ({"objective": lambda x: np.zeros(len(x) + 1)}, "expected"),
    ],
)
def test_bad_arguments_raise_config_error(call: dict, words: str) -> None:
    args = {"objective": sphere, "lower": LOWER, "upper": UPPER} | call
    with pytest.raises(ConfigError, match=words):
        minimize_swarm(
            args.pop("objective"), args.pop("lower"), args.pop("upper"), settings=SHORT, **args
        )


@pytest.mark.parametrize("algorithm", ["cso", "mcso"])
def test_relative_c2_makes_the_run_independent_of_objective_units(algorithm: str) -> None:
    # A power-of-two scale is exact in floating point, so the runs must agree bit for bit.
    runs = {
        (c2, k): minimize_swarm(
            lambda x, k=k: k * sphere(x),
            LOWER,
            UPPER,
            algorithm=algorithm,
            settings=SwarmSettings(iterations=60, c2=c2),
            seed=4,
        )
        for c2 in ("relative", "raw")
        for k in (1.0, 1024.0)
    }
    assert np.array_equal(runs["relative", 1.0].x, runs["relative", 1024.0].x)
    assert np.array_equal(1024.0 * runs["relative", 1.0].history, runs["relative", 1024.0].history)
    assert not np.array_equal(runs["raw", 1.0].x, runs["raw", 1024.0].x)


@pytest.mark.parametrize(("algorithm", "memory"), [("cso", "personal_best"), ("mcso", "current")])
def test_auto_memory_is_each_algorithms_own_rule(algorithm: str, memory: str) -> None:
    def run(memory: str) -> np.ndarray:
        settings = SwarmSettings(iterations=40, memory=memory)
        return minimize_swarm(
            sphere, LOWER, UPPER, algorithm=algorithm, settings=settings, seed=5
        ).history

    assert np.array_equal(run("auto"), run(memory))
    other = "current" if memory == "personal_best" else "personal_best"
    assert not np.array_equal(run("auto"), run(other))


@pytest.mark.parametrize("algorithm", ["mcso", "cso"])
def test_best_following_coordinates_refine_where_fixed_origins_stall(algorithm):
    """The default search coordinates follow the best point, so the contraction of mCSO's
    w * X terms (and CSO's X-proportional rooster steps) refine around it; with the origin fixed
    at nominal or at zero the swarm stalls far from a shifted sphere's optimum."""
    d = 27
    opt = np.random.default_rng(0).uniform(-0.3, 0.3, d)

    def shifted_sphere(x):
        return ((x - 5.0 - opt) ** 2).sum(axis=1)

    def final(coordinates):
        return minimize_swarm(
            shifted_sphere,
            np.full(d, 4.0),
            np.full(d, 6.0),
            x0=np.full(d, 5.0),
            algorithm=algorithm,
            seed=1,
            settings=SwarmSettings(iterations=500, coordinates=coordinates),
        ).fun

    best = final("best")
    assert best < 1e-3
    assert final("centred") > 30 * best and final("raw") > 30 * best
