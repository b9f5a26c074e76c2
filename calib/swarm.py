"""Chicken swarm optimisation (CSO) and the paper's adaptive variant (mCSO) over a box.

A generic, batched minimiser in the style of ``scipy.optimize``: plain arrays in, a
:class:`SwarmResult` out. The objective sees the whole swarm at once, ``objective(X) -> F`` with
``X`` of shape (P, D) in the caller's units, and is called exactly once per iteration.

Equations are those of Xu, Xia, Zhong (2023): CSO in section 3.1 (eqs 10 to 15, as Meng et al.
2014 give it) and mCSO in section 3.2 (eqs 16 to 21, steps 1 to 7). Where the paper is ambiguous
or wrong, the choice made is stated at the code that makes it and in ``docs/optimisers.md``, and
the alternatives are :class:`SwarmSettings` switches so ``bench/swarm.py`` can show their effect:

* eq 13 is read as ``C1 = exp((f_i - f_r1) / (|f_i| + eps))`` (as printed it is always 1);
* ``c2``: eqs 14 and 20 use raw fitness differences, which depend on the objective's units and
  overflow; the default divides by ``|f_i| + eps`` like eqs 11 and 13 (``"relative"``);
* ``max_exponent``: every exponent of eqs 11, 13, 14 and 20 is capped, so nothing overflows;
* ``fl_range``: the chick's FL is drawn from the paper's [0, 2] (Meng's code uses [0.5, 0.9]);
* ``memory``: CSO moves from each chicken's personal best and keeps a move only if it improves
  it (Meng's reference code, which section 3.1 follows); mCSO moves from and always keeps the
  current positions, remembering only the best (steps 1 to 7 have no other memory); each
  algorithm can be run either way;
* ``coordinates``: the search runs in centred, normalised coordinates ``z = (X - x0) / half_width``
  so the origin that mCSO's ``w * X`` terms contract toward is the nominal point ``x0``.

The per-iteration update is one numba kernel over the whole swarm, with random numbers drawn in
blocks, so the optimiser's own cost is a few tens of microseconds per iteration.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from armcal.base.errors import ConfigError
from armcal.calib.jitcache import njit

ALGORITHMS = ("cso", "mcso")
COORDINATES = ("best", "centred", "raw")
MEMORIES = ("auto", "personal_best", "current")
C2_FORMS = ("relative", "raw")

#: Iterations' worth of random numbers drawn per Generator call (speed only: each kind of draw
#: has its own stream, consumed in order, so the block size does not change any result).
_BLOCK = 64
#: The eps of eqs 11, 13 (and of the relative form of 14 and 20): only keeps 0/0 away.
_EPS = 1e-300


def _check_int(name: str, value: object, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _check_floats(name: str, value: object, n: int) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be {n} numbers, got {value!r}") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"{name} must be {n} finite numbers, got {value!r}")
    return vals


def _check_choice(name: str, value: str, valid: tuple[str, ...]) -> None:
    if value not in valid:
        raise ConfigError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")


@dataclass(frozen=True)
class SwarmSettings:
    """Every setting of the swarm; the defaults are the paper's, or the documented choice.

    Validated on construction: a bad value raises :class:`ConfigError` naming the setting.
    """

    #: Swarm size P (paper section 4: 100).
    n_chickens: int = 100
    #: Fractions of roosters, hens, chicks (paper 2:6:2); counts rounded, hens take the rest.
    role_fractions: tuple[float, float, float] = (0.2, 0.6, 0.2)
    #: G, iterations between re-ranking into roles and families (paper: 10).
    regroup_every: int = 10
    #: maxgen, the iteration limit; also the horizon of mCSO's weights w1, w2 (paper: 5000).
    iterations: int = 5000
    #: Range of the chick's following coefficient FL, eq 15/21: the paper's [0, 2] (the default;
    #: better in bench/swarm.py); Meng's reference code and most implementations use [0.5, 0.9].
    fl_range: tuple[float, float] = (0.0, 2.0)
    #: Search coordinates, whose origin mCSO's w*X terms contract toward (eqs 18, 19, 21) and
    #: CSO's rooster steps scale with (eq 10): "best" z = (X - X_best) / half_width, the origin
    #: following the best point found so far (the default: the contraction then refines around
    #: the best instead of dragging the swarm back to a fixed point; about 30 to 60 times better
    #: F on the arm, see bench/swarm.py); "centred" z = (X - x0) / half_width, the origin fixed
    #: at x0 (the nominal arm); "raw" z = X in the caller's units (the origin at X = 0).
    coordinates: str = "best"
    #: "personal_best": move from each chicken's best point and keep a move only if it improves
    #: it (Meng's code; roles ranked by personal best). "current": move from and always keep the
    #: current position, only the overall best is remembered (the paper's steps 1-7). "auto":
    #: personal_best for cso, current for mcso (the literal sources; both better on the arm).
    memory: str = "auto"
    #: Form of C2 (eqs 14, 20): "relative" exp((f_r2 - f_i) / (|f_i| + eps)), unit-free;
    #: "raw" exp(f_r2 - f_i) as printed (depends on the objective's units).
    c2: str = "relative"
    #: Cap on the exponent of every exp() in eqs 11, 13, 14, 20 (so C1, C2 <= e**cap).
    max_exponent: float = 1.0
    #: Call the progress callback every this many iterations (and after the last one).
    callback_every: int = 1

    def __post_init__(self) -> None:
        _check_int("n_chickens", self.n_chickens, 3)
        _check_int("regroup_every", self.regroup_every, 1)
        _check_int("iterations", self.iterations, 1)
        _check_int("callback_every", self.callback_every, 1)
        fr = _check_floats("role_fractions", self.role_fractions, 3)
        if min(fr) <= 0 or abs(sum(fr) - 1.0) > 1e-9:
            raise ConfigError(
                f"role_fractions {self.role_fractions} must be three positive fractions "
                f"(roosters, hens, chicks) summing to 1, e.g. (0.2, 0.6, 0.2)"
            )
        nr, nh, nc = self.role_counts()
        if min(nr, nh, nc) < 1:
            raise ConfigError(
                f"role_fractions {self.role_fractions} with n_chickens={self.n_chickens} give "
                f"{nr} roosters, {nh} hens, {nc} chicks; each role needs at least one chicken"
            )
        lo, hi = _check_floats("fl_range", self.fl_range, 2)
        if lo > hi:
            raise ConfigError(f"fl_range {self.fl_range} must be (low, high) with low <= high")
        _check_choice("coordinates", self.coordinates, COORDINATES)
        _check_choice("memory", self.memory, MEMORIES)
        _check_choice("c2", self.c2, C2_FORMS)
        cap = _check_floats("max_exponent", (self.max_exponent,), 1)[0]
        if cap < 0:
            raise ConfigError(f"max_exponent must be >= 0, got {self.max_exponent}")

    def role_counts(self) -> tuple[int, int, int]:
        """Numbers of roosters, hens and chicks: roosters and chicks rounded, hens the rest."""
        n = self.n_chickens
        nr = round(self.role_fractions[0] * n)
        nc = round(self.role_fractions[2] * n)
        return nr, n - nr - nc, nc


@dataclass
class SwarmResult:
    """Outcome of :func:`minimize_swarm`."""

    #: (D,) best point found, in the caller's units; it is a point the objective was called on.
    x: np.ndarray
    #: Objective at ``x``.
    fun: float
    #: (nit + 1,) best-so-far objective after each iteration (the paper's Fig 5); index 0 is the
    #: initial swarm. Non-increasing.
    history: np.ndarray
    #: Points evaluated: n_chickens per objective call (nit + 1 calls).
    nfev: int
    #: Iterations done (excluding the evaluation of the initial swarm).
    nit: int
    #: True when the run was stopped by ``cancel``; ``x`` and ``fun`` are then the best so far.
    cancelled: bool
    message: str
    algorithm: str


def minimize_swarm(
    objective: Callable[[np.ndarray], np.ndarray],
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    x0: np.ndarray | None = None,
    algorithm: str = "mcso",
    settings: SwarmSettings = SwarmSettings(),  # frozen, so a shared default is safe
    seed: int | np.random.SeedSequence | np.random.Generator | None = None,
    callback: Callable[[int, float, np.ndarray], None] | None = None,
    cancel: threading.Event | Callable[[], bool] | None = None,
) -> SwarmResult:
    """Minimise ``objective`` over the box ``[lower, upper]`` with CSO or mCSO.

    ``objective(X)`` gets the whole swarm, shape (n_chickens, D), in caller units, and returns
    (n_chickens,) values; non-finite values count as +inf. ``x0`` (default mid-box) is the centre
    of the centred coordinates and the first member of the initial swarm, so the result is never
    worse than ``x0``. ``seed`` (an int, SeedSequence or Generator) makes the run repeatable.
    ``callback(iteration, best_f, best_x)`` reports progress; ``cancel`` (an Event or a
    zero-argument callable) stops the run at the next iteration, returning the best so far with
    ``cancelled=True``.

    Raises:
        ConfigError: unknown algorithm, bad bounds or x0, or an objective returning a wrong shape.
    """
    if algorithm not in ALGORITHMS:
        raise ConfigError(f"unknown swarm algorithm {algorithm!r}; valid: {', '.join(ALGORITHMS)}")
    if not isinstance(settings, SwarmSettings):
        raise ConfigError(f"settings must be a SwarmSettings, got {type(settings).__name__}")
    lower, upper, x0 = _check_box(lower, upper, x0)
    is_cancelled = _cancel_check(cancel)
    frame = _Frame.of(settings.coordinates, x0, lower, upper)
    rng_init, *rngs = _streams(seed)
    swarm = _initial_swarm(objective, frame, lower, upper, x0, settings.n_chickens, rng_init)
    history, cancelled = _iterate(
        objective,
        settings,
        algorithm == "mcso",
        frame,
        lower,
        upper,
        swarm,
        rngs,
        callback,
        is_cancelled,
    )
    nit = history.size - 1
    if cancelled:
        message = f"cancelled after {nit} of {settings.iterations} iterations"
    else:
        message = f"{nit} iterations done"
    return SwarmResult(
        x=swarm.xbest,
        fun=swarm.fbest,
        history=history,
        nfev=settings.n_chickens * (nit + 1),
        nit=nit,
        cancelled=cancelled,
        message=message,
        algorithm=algorithm,
    )


# --- the steps of one run -----------------------------------------------------------------------


def _streams(
    seed: int | np.random.SeedSequence | np.random.Generator | None,
) -> list[np.random.Generator]:
    """One stream per kind of draw (initial swarm, regrouping, hens' rand, roosters' randn,
    rival picks), each consumed in order, so the block size of the per-iteration draws cannot
    change the result."""
    if isinstance(seed, np.random.Generator):
        return seed.spawn(5)
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return [np.random.default_rng(c) for c in ss.spawn(5)]


@dataclass(frozen=True)
class _Frame:
    """The search coordinates: X = offset + z * scale (an exact identity for "raw"), and the
    box in them."""

    offset: np.ndarray
    scale: np.ndarray
    zlo: np.ndarray
    zhi: np.ndarray

    @classmethod
    def of(cls, coordinates: str, x0: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> _Frame:
        if coordinates in ("best", "centred"):
            offset, scale = x0, (upper - lower) / 2.0
        else:
            offset, scale = np.zeros(x0.size), np.ones(x0.size)
        return cls(offset, scale, (lower - offset) / scale, (upper - offset) / scale)


class _Draws:
    """The per-iteration random numbers, drawn ``_BLOCK`` iterations at a time."""

    def __init__(
        self,
        s: SwarmSettings,
        mcso: bool,
        d: int,
        rng_hens: np.random.Generator,
        rng_normal: np.random.Generator,
        rng_pick: np.random.Generator,
    ) -> None:
        self._s, self._mcso, self._d = s, mcso, d
        self._rng_hens, self._rng_normal, self._rng_pick = rng_hens, rng_normal, rng_pick
        self._blocks: tuple[np.ndarray, np.ndarray, np.ndarray] = (
            np.empty(0),
            np.empty(0),
            np.empty(0),
        )

    def next(self, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Iteration ``t``'s roosters' normals, hens' uniforms and rival picks."""
        k = (t - 1) % _BLOCK
        if k == 0:
            s, d = self._s, self._d
            nr, nh, _ = s.role_counts()
            nb = min(_BLOCK, s.iterations - t + 1)
            u_hens = self._rng_hens.random((nb, nh, 2, d))
            if self._mcso:  # eq 18 and 19 need no rooster noise and no random rival
                normals, u_pick = np.empty((nb, 0, d)), np.empty((nb, 0))
            else:
                normals = self._rng_normal.standard_normal((nb, nr, d))
                u_pick = self._rng_pick.random((nb, nr + nh))
            self._blocks = (normals, u_hens, u_pick)
        normals, u_hens, u_pick = self._blocks
        return normals[k], u_hens[k], u_pick[k]


class _Families:
    """Step 3, mod(iter, G) = 1: the roles and families of the latest regrouping."""

    def __init__(self, s: SwarmSettings) -> None:
        self._s = s
        empty = np.empty(0, np.int64)
        self.roosters = self.hens = self.chicks = self.mates = self.mothers = empty
        self.fl = np.empty(0)

    def regroup(self, f: np.ndarray, rng: np.random.Generator) -> None:
        """Rank by fitness (personal best fitness when greedy), best nr roosters, worst nc
        chicks; each hen joins a random rooster's family and each chick follows a random hen,
        with its FL drawn once per regrouping (Meng)."""
        nr, nh, nc = self._s.role_counts()
        order = np.argsort(f, kind="stable")
        self.roosters, self.hens, self.chicks = order[:nr], order[nr : nr + nh], order[nr + nh :]
        self.mates = rng.integers(0, nr, nh)
        self.mothers = self.hens[rng.integers(0, nh, nc)]
        self.fl = rng.uniform(self._s.fl_range[0], self._s.fl_range[1], nc)


@dataclass
class _Swarm:
    """The state a run carries from one iteration to the next: every chicken's position in
    search coordinates and its F, and the best point found (in both coordinates) with its F."""

    z: np.ndarray
    f: np.ndarray
    zbest: np.ndarray
    xbest: np.ndarray
    fbest: float


def _initial_swarm(
    objective: Callable[[np.ndarray], np.ndarray],
    frame: _Frame,
    lower: np.ndarray,
    upper: np.ndarray,
    x0: np.ndarray,
    p: int,
    rng: np.random.Generator,
) -> _Swarm:
    """Steps 1-2: initial swarm uniform in the box, x0 as its first member; evaluate."""
    x_init = lower + rng.random((p, lower.size)) * (upper - lower)
    x_init[0] = x0
    z = np.clip((x_init - frame.offset) / frame.scale, frame.zlo, frame.zhi)
    x_eval = np.clip(frame.offset + z * frame.scale, lower, upper)
    f = _evaluate(objective, x_eval, p)
    ibest = int(np.argmin(f))
    return _Swarm(z, f, z[ibest].copy(), x_eval[ibest].copy(), float(f[ibest]))


def _iterate(
    objective: Callable[[np.ndarray], np.ndarray],
    s: SwarmSettings,
    mcso: bool,
    frame: _Frame,
    lower: np.ndarray,
    upper: np.ndarray,
    swarm: _Swarm,
    rngs: list[np.random.Generator],
    callback: Callable[[int, float, np.ndarray], None] | None,
    is_cancelled: Callable[[], bool],
) -> tuple[np.ndarray, bool]:
    """Steps 3-7, iterated on ``swarm`` until the last iteration or a cancel: the best-so-far
    history (the initial swarm's first), and whether the run was cancelled."""
    rng_roles, rng_hens, rng_normal, rng_pick = rngs
    greedy = s.memory == "personal_best" or (s.memory == "auto" and not mcso)
    history = np.empty(s.iterations + 1)
    history[0] = swarm.fbest
    draws = _Draws(s, mcso, lower.size, rng_hens, rng_normal, rng_pick)
    families = _Families(s)
    nit, cancelled = 0, False
    for t in range(1, s.iterations + 1):
        if is_cancelled():
            cancelled = True
            break
        normals, u_hens, u_pick = draws.next(t)
        if (t - 1) % s.regroup_every == 0:
            families.regroup(swarm.f, rng_roles)
        z_trial, x_trial = _move(
            s, families, frame, swarm, t, mcso, normals, u_hens, u_pick, lower, upper
        )
        f_trial = _evaluate(objective, x_trial, s.n_chickens)
        swarm.fbest = _accept(
            swarm.z,
            swarm.f,
            z_trial,
            x_trial,
            f_trial,
            greedy,
            swarm.zbest,
            swarm.xbest,
            swarm.fbest,
        )
        history[t] = swarm.fbest
        nit = t
        if callback is not None and (t % s.callback_every == 0 or t == s.iterations):
            callback(t, swarm.fbest, swarm.xbest.copy())
    return history[: nit + 1].copy(), cancelled


def _move(
    s: SwarmSettings,
    families: _Families,
    frame: _Frame,
    swarm: _Swarm,
    t: int,
    mcso: bool,
    normals: np.ndarray,
    u_hens: np.ndarray,
    u_pick: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Steps 4-6: every chicken's trial position, in search coordinates and caller units, with
    eq 16 and 17's weights for iteration ``t``."""
    w1 = math.sin(math.pi / 2 * t / s.iterations)
    w2 = math.cos(math.pi / 2 * t / s.iterations)
    z = swarm.z
    z_trial = np.empty_like(z)
    x_trial = np.empty_like(z)
    # "best" coordinates: shift the origin to the best point for this move, and back.
    zb = swarm.zbest.copy() if s.coordinates == "best" else np.zeros(z.shape[1])
    fam = families
    _propose(
        z - zb,
        swarm.f,
        swarm.zbest - zb,
        swarm.fbest,
        fam.roosters,
        fam.hens,
        fam.mates,
        fam.chicks,
        fam.mothers,
        fam.fl,
        normals,
        u_hens,
        u_pick,
        mcso,
        w1,
        w2,
        s.c2 == "relative",
        float(s.max_exponent),
        frame.zlo - zb,
        frame.zhi - zb,
        frame.offset + zb * frame.scale,
        frame.scale,
        lower,
        upper,
        z_trial,
        x_trial,
    )
    z_trial += zb
    return z_trial, x_trial


# --- the kernels --------------------------------------------------------------------------------


@njit(cache=True)
def _capped_exp(a: float, cap: float) -> float:
    """exp(a) with a capped at ``cap``; NaN (from inf - inf of a failed evaluation) counts as 0."""
    if a > cap:
        a = cap
    elif a != a:
        a = 0.0
    return math.exp(a)


@njit(cache=True)
def _propose(
    z,
    f,
    zbest,
    fbest,
    roosters,
    hens,
    mates,
    chicks,
    mothers,
    fl,
    normals,
    u_hens,
    u_pick,
    mcso,
    w1,
    w2,
    c2_relative,
    cap,
    zlo,
    zhi,
    offset,
    scale,
    lower,
    upper,
    z_out,
    x_out,
):
    """Move every chicken once from the state (z, f), all from the same state (synchronous).

    Meng's reference code moves chickens one after another, each seeing the moves before it;
    with a batched objective all moves use the state at the start of the iteration.
    """
    _move_roosters(z, f, zbest, roosters, normals, u_pick, mcso, w1, w2, cap, z_out)
    _move_hens(
        z, f, zbest, fbest, roosters, hens, mates, u_hens, u_pick, mcso, w2, c2_relative, cap, z_out
    )
    _move_chicks(z, chicks, mothers, fl, w2 if mcso else 1.0, z_out)
    _clip_to_box(z_out, zlo, zhi, offset, scale, lower, upper, x_out)


@njit(cache=True)
def _move_roosters(z, f, zbest, roosters, normals, u_pick, mcso, w1, w2, cap, z_out):
    """The roosters' moves: toward the best point (mCSO) or a random step (CSO)."""
    nr, d = roosters.size, z.shape[1]
    for a in range(nr):
        i = roosters[a]
        if mcso:
            # eq 18: X = w1 X + w2 (Xbest - X)
            for j in range(d):
                z_out[i, j] = w1 * z[i, j] + w2 * (zbest[j] - z[i, j])
        else:
            # eq 10, 11: X (1 + N(0, sigma)) against a random other rooster k. Like Meng's code
            # the value of eq 11 is used as the standard deviation itself (the paper calls it
            # sigma^2 but says randn has standard deviation sigma).
            sigma = 1.0
            if nr > 1:
                b = int(u_pick[a] * (nr - 1))
                if b >= a:
                    b += 1
                kk = roosters[b]
                if f[i] > f[kk]:
                    sigma = _capped_exp((f[kk] - f[i]) / (abs(f[i]) + _EPS), cap)
            for j in range(d):
                z_out[i, j] = z[i, j] * (1.0 + sigma * normals[a, j])


@njit(cache=True)
def _move_hens(
    z, f, zbest, fbest, roosters, hens, mates, u_hens, u_pick, mcso, w2, c2_relative, cap, z_out
):
    """The hens' moves: toward their own rooster and toward the best point (mCSO) or a random
    chicken ranked above them (CSO)."""
    nr, nh, d = roosters.size, hens.size, z.shape[1]
    for a in range(nh):
        i = hens[a]
        r1 = roosters[mates[a]]
        # eq 13 as corrected: C1 = exp((f_i - f_r1) / (|f_i| + eps)), r1 the hen's own rooster.
        c1 = _capped_exp((f[i] - f[r1]) / (abs(f[i]) + _EPS), cap)
        if mcso:
            # eq 19, 20: second pull toward the best point, self term weighted by w2.
            r2, f2, self_w = -1, fbest, w2
        else:
            # eq 12, 14: r2 != r1 a random chicken ranked above hen i at the last regrouping
            # ("f(X_r2) better than f(X_i)", as Meng's code draws it), so C2 <= 1 at that time.
            self_w = 1.0
            above = nr + a - 1  # ranks 0 .. nr+a-1 without the hen's own rooster
            if above >= 1:
                b = int(u_pick[nr + a] * above)
                if b >= mates[a]:
                    b += 1
                r2 = roosters[b] if b < nr else hens[b - nr]
            else:
                r2 = r1
            f2 = f[r2]
        e2 = f2 - f[i]
        if c2_relative:
            e2 = e2 / (abs(f[i]) + _EPS)
        c2 = _capped_exp(e2, cap)
        for j in range(d):
            target = zbest[j] if r2 < 0 else z[r2, j]
            z_out[i, j] = (
                self_w * z[i, j]
                + c1 * u_hens[a, 0, j] * (z[r1, j] - z[i, j])
                + c2 * u_hens[a, 1, j] * (target - z[i, j])
            )


@njit(cache=True)
def _move_chicks(z, chicks, mothers, fl, self_w, z_out):
    """The chicks' moves, eq 15 / 21: follow the mother with coefficient FL (the self term
    weighted by w2 in mCSO)."""
    d = z.shape[1]
    for a in range(chicks.size):
        i, mo = chicks[a], mothers[a]
        for j in range(d):
            z_out[i, j] = self_w * z[i, j] + fl[a] * (z[mo, j] - z[i, j])


@njit(cache=True)
def _clip_to_box(z_out, zlo, zhi, offset, scale, lower, upper, x_out):
    """Clip to the box (paper section 4), then map to caller units, clipped again so rounding in
    offset + z * scale can never step outside [lower, upper]."""
    d = z_out.shape[1]
    for i in range(z_out.shape[0]):
        for j in range(d):
            v = min(max(z_out[i, j], zlo[j]), zhi[j])
            z_out[i, j] = v
            x_out[i, j] = min(max(offset[j] + v * scale[j], lower[j]), upper[j])


@njit(cache=True)
def _accept(z, f, z_trial, x_trial, f_trial, greedy, zbest, xbest, fbest):
    """Take the evaluated moves into the state and update the best point; return best F.

    Greedy (personal best): a chicken keeps its move only if it improves on its own F.
    """
    for i in range(z.shape[0]):
        ft = f_trial[i]
        if greedy and not ft < f[i]:
            continue
        f[i] = ft
        z[i, :] = z_trial[i, :]
        if ft < fbest:
            fbest = ft
            zbest[:] = z_trial[i, :]
            xbest[:] = x_trial[i, :]
    return fbest


# --- checks -------------------------------------------------------------------------------------


def _evaluate(objective: Callable[[np.ndarray], np.ndarray], x: np.ndarray, p: int) -> np.ndarray:
    """One batched objective call; non-finite values become +inf so they are never 'best'."""
    f = np.asarray(objective(x), dtype=float)
    if f.shape != (p,):
        raise ConfigError(
            f"objective returned shape {f.shape} for a swarm of shape {x.shape}; expected ({p},)"
        )
    if not np.isfinite(f).all():
        f = np.where(np.isfinite(f), f, np.inf)
    return f


def _check_box(
    lower: np.ndarray, upper: np.ndarray, x0: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo = np.array(lower, dtype=float)
    hi = np.array(upper, dtype=float)
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        raise ConfigError(
            f"lower and upper must be 1-D arrays of the same length, got {lo.shape} and {hi.shape}"
        )
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise ConfigError("lower and upper bounds must be finite")
    bad = np.flatnonzero(~(lo < hi))
    if bad.size:
        j = int(bad[0])
        raise ConfigError(f"bounds need lower < upper; index {j} has {lo[j]} >= {hi[j]}")
    if x0 is None:
        return lo, hi, (lo + hi) / 2.0
    c = np.array(x0, dtype=float)
    if c.shape != lo.shape:
        raise ConfigError(f"x0 has shape {c.shape}, bounds have {lo.shape}")
    if not np.isfinite(c).all():
        raise ConfigError("x0 must be finite")
    out = np.flatnonzero((c < lo) | (c > hi))
    if out.size:
        j = int(out[0])
        raise ConfigError(f"x0[{j}] = {c[j]} lies outside its bounds [{lo[j]}, {hi[j]}]")
    return lo, hi, c


def _cancel_check(cancel: threading.Event | Callable[[], bool] | None) -> Callable[[], bool]:
    if cancel is None:
        return lambda: False
    if hasattr(cancel, "is_set"):
        return cancel.is_set
    if callable(cancel):
        return cancel
    raise ConfigError("cancel must be a threading.Event or a zero-argument callable")
