"""Identification of an arm's parameters from cone data: the whole, trustworthy procedure.

0. Screen the poses (:mod:`armcal.calib.outliers`): a pose filed under the wrong seat or lying far
   from its seat's mean at a robust fit is excluded and named, an impossible length reference
   refused (:mod:`armcal.calib.plausibility`); the rest of the procedure sees the kept poses only.
1. Split the poses of every seat into training and held-out poses (seeded).
2. Find, from the training data, what it cannot see (:mod:`armcal.calib.identifiability`):
   a. exact blind directions of the objective: the Jacobian of the distances E_k at a generic
      point near nominal (rigid motions of the base, ``d6 + lz``, parallel joint offsets);
   b. the global scale: without a length reference it is held by fixing the longest nominal
      length (``a2`` on the Table 1 arm), so lengths come out relative to it; with one, the
      distance between two seats' mean tips is a residual and the scale is identified;
   c. weakly seen directions at a first least-squares fit: those whose 1-sigma uncertainty
      exceeds ``weak_std_mm`` (lengths in mm, angles as mm at the arm's reach); the fit runs on
      the swarm's subset (:mod:`armcal.calib.subset`), the uncertainty is judged on every pose.
   Held parameters stay at nominal and are named in the result.
3. Run the algorithm on the free parameters: ``lm`` (least squares from nominal), ``mcso`` or
   ``cso`` (the swarm on F, plus a smoothed |distance - length| per length reference), or
   ``mcso+lm`` (mCSO, then least squares from its best: the default). The swarm sees at most
   200 poses per seat (:mod:`armcal.calib.subset`), least squares every training pose.
4. Report F and the statistics before and after on training and held-out poses, the length
   errors, the condition number, each identified parameter's standard deviation and strongly
   correlated pairs, and the predicted accuracy at the profile's workspace test points
   (:mod:`armcal.calib.volumetric`); refuse when the data cannot support the result (a written
   parameter far outside its profile bounds among them).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from armcal.base.errors import ConfigError, IdentificationError
from armcal.calib.algorithms import ALGORITHMS
from armcal.calib.identifiability import Uncertainty, choose_held, exact_held, uncertainty
from armcal.calib.leastsq import fit_least_squares
from armcal.calib.metrics import SeatStatistics, seat_statistics
from armcal.calib.objective import objective, objective_and_means
from armcal.calib.outliers import Screening, screen_poses
from armcal.calib.parameters import IS_ANGLE, N_PARAMS, NAMES, to_table
from armcal.calib.plausibility import check_consistency, check_parameter_bounds
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference, ResidualModel
from armcal.calib.subset import SWARM_POSES_PER_SEAT, representative
from armcal.calib.swarm import SwarmResult, SwarmSettings, minimize_swarm
from armcal.calib.volume import COVERAGE
from armcal.calib.volumetric import AccuracyPrediction, predict_from_data

#: Fewest training poses per seat, and how many residuals per free parameter at least.
MIN_TRAIN_PER_SEAT = 12
MIN_REDUNDANCY = 3
#: The swarm's length term is |distance - length| with its corner rounded over this width (mm):
#: a sharp |e| let mCSO stall on the ridge it makes (2 runs in 4 at 8x instead of 300x).
LENGTH_SMOOTHING_MM = 0.05
#: Fewest parameter directions the data must see to be worth a calibration.
MIN_SEEN = 10
#: Fewest held-out poses per seat that can validate a fit (a seat's F needs a spread to judge).
MIN_HOLDOUT_PER_SEAT = 4
#: The algorithms whose result is that of least squares (after the swarm, for mcso+lm).
_REFINED = ("lm", "mcso+lm")


@dataclass(frozen=True)
class IdentifySettings:
    """How an identification runs; everything has a default."""

    algorithm: str = "mcso+lm"
    seed: int = 0
    #: Fraction of each seat's poses held out for validation (0 disables validation).
    holdout_fraction: float = 0.25
    #: Hold directions whose 1-sigma uncertainty exceeds this, in mm (angles as mm at reach).
    weak_std_mm: float = 5.0
    swarm: SwarmSettings = field(default_factory=SwarmSettings)
    #: Coverage of the predicted accuracy's upper bounds (armcal.calib.volumetric).
    coverage: float = COVERAGE

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ConfigError(
                f"unknown algorithm {self.algorithm!r}; valid: {', '.join(ALGORITHMS)}"
            )
        if not 0.0 <= self.holdout_fraction < 0.9:
            raise ConfigError(f"holdout_fraction {self.holdout_fraction} must be in [0, 0.9)")
        if not self.weak_std_mm > 0:
            raise ConfigError("weak_std_mm must be positive")
        if not 0.5 <= self.coverage < 1.0:
            raise ConfigError(f"coverage {self.coverage!r} must be at least 0.5 and below 1")


@dataclass(frozen=True)
class Evaluation:
    """F (mm) and statistics of one parameter vector on one set of poses."""

    objective_mm: float
    seats: list[SeatStatistics]
    length_errors_mm: dict[str, float]

    def to_dict(self) -> dict:
        return {
            "objective_mm": self.objective_mm,
            "seats": [s.to_dict() for s in self.seats],
            "length_errors_mm": self.length_errors_mm,
        }


@dataclass
class Identification:
    """The outcome: identified parameters (27,) and everything needed to trust them."""

    parameters: np.ndarray
    algorithm: str
    free: list[str]
    held: list[str]
    scale_held_by: str | None
    train_poses: int
    holdout_poses: int
    #: Nominal and the fit on the training poses, evaluated on "train" and "holdout" poses.
    before: dict[str, Evaluation]
    after: dict[str, Evaluation]
    #: Nominal ("before") and the written parameters ("after") on all poses.
    written: dict[str, Evaluation]
    precision: Uncertainty
    #: Predicted parameter-induced errors at the profile's test points
    #: (:mod:`armcal.calib.volumetric`).
    accuracy: AccuracyPrediction
    history: np.ndarray
    time_s: float
    data_sha256: str
    #: Poses left out of the fit (:mod:`armcal.calib.outliers`); the counts above are of the rest.
    screening: Screening
    notes: list[str] = field(default_factory=list)

    @property
    def validation(self) -> Evaluation:
        """The training fit on the held-out poses (on the training poses when none were held
        out): what the result is validated and judged on."""
        return self.after.get("holdout", self.after["train"])

    def to_dict(self) -> dict:
        return {
            "parameters": to_table(self.parameters),
            "algorithm": self.algorithm,
            "free": self.free,
            "held_fixed": self.held,
            "scale_held_by": self.scale_held_by,
            "train_poses": self.train_poses,
            "holdout_poses": self.holdout_poses,
            "objective_mm": {
                **{
                    f"{when}_{part}": ev[part].objective_mm
                    for when, ev in (("before", self.before), ("after", self.after))
                    for part in ev
                },
                "before_all": self.written["before"].objective_mm,
                "written_all": self.written["after"].objective_mm,
            },
            "before": {k: v.to_dict() for k, v in self.before.items()},
            "after": {k: v.to_dict() for k, v in self.after.items()},
            "written": {k: v.to_dict() for k, v in self.written.items()},
            "condition_number": self.precision.condition_number,
            "std": self.precision.std,
            "correlated": [list(p) for p in self.precision.correlated],
            "accuracy": self.accuracy.to_dict(),
            "history_mm": [float(v) for v in self.history],
            "time_s": self.time_s,
            "data_sha256": self.data_sha256,
            **self.screening.to_dict(),
            "notes": self.notes,
        }


def held_out_count(poses: int, fraction: float) -> int:
    """How many of a seat's ``poses`` the split holds out for validation."""
    return round(fraction * poses)


def seat_counts(data: PoseData) -> dict[str, int]:
    """How many poses each seat of ``data`` has."""
    return {seat: int(np.sum(data.seat_index == i)) for i, seat in enumerate(data.seat_names)}


def check_pose_counts(counts: Mapping[str, int], holdout_fraction: float) -> None:
    """Refuse seat pose counts the identification cannot use, given the held-out share.

    The one rule for both times it matters: ``armcal calibrate`` asks it before the capture
    starts (counts: the poses it will capture), :func:`identify` on the data it was given.

    Raises:
        IdentificationError: too few training poses in a seat or in all, or too few held out.
    """
    total = 0
    for seat, n in counts.items():
        held = held_out_count(n, holdout_fraction)
        if n - held < MIN_TRAIN_PER_SEAT:
            raise IdentificationError(
                f"too few poses in seat {seat}: {n - held} for training, at least "
                f"{MIN_TRAIN_PER_SEAT} needed (plus the held-out share, {held} of {n}); "
                "capture more poses in that seat"
            )
        if holdout_fraction > 0 and held < MIN_HOLDOUT_PER_SEAT:
            needed = math.ceil(100 * MIN_HOLDOUT_PER_SEAT / n) / 100
            raise IdentificationError(
                f"holdout {holdout_fraction:g} leaves {held} held-out poses in seat {seat}, too "
                f"few to validate the fit (at least {MIN_HOLDOUT_PER_SEAT} per seat): hold out "
                f"{needed:g} or more, or 0 to skip the validation"
            )
        total += n - held
    if total < N_PARAMS:
        raise IdentificationError(
            f"too few poses: {total} for training, at least {N_PARAMS} are needed to judge "
            "which of the 27 parameters the data can see (plus the held-out share); capture more"
        )


def split_holdout(data: PoseData, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of training and held-out poses: ``fraction`` of every seat, drawn with ``seed``."""
    rng = np.random.default_rng(seed)
    train, hold = [], []
    for i in range(len(data.seat_names)):
        idx = rng.permutation(np.flatnonzero(data.seat_index == i))
        k = held_out_count(len(idx), fraction)
        hold.append(idx[:k])
        train.append(idx[k:])
    return np.sort(np.concatenate(train)), np.sort(np.concatenate(hold))


def identify(
    data: PoseData,
    profile: ArmProfile,
    *,
    lengths: tuple[LengthReference, ...] = (),
    settings: IdentifySettings = IdentifySettings(),
    progress: Callable[[str, int, float], None] | None = None,
    cancel: threading.Event | None = None,
) -> Identification:
    """Identify ``profile``'s arm from ``data``; see the module docstring for the procedure.

    ``progress(stage, iteration, best_f_mm)`` reports progress: stage ``"identifiability"``,
    the swarm's algorithm (``"mcso"``/``"cso"``, every iteration), ``"least squares"``,
    ``"validation"`` and ``"refit"``, in that order, each when it starts (those the algorithm
    and hold-out use); ``best_f_mm`` is the best training F so far. ``cancel`` stops a swarm
    early.

    Raises:
        ConfigError: a length names a seat not in the data.
        IdentificationError: too few poses, too little variety, or a fit worse than nominal on
            held-out poses; the message says what to collect.
    """
    start = time.perf_counter()
    ResidualModel(data, lengths, profile.nominal)  # refuse a length naming an absent seat first
    data_sha256 = data.digest()
    screening, data = _screen(data, profile, lengths, settings)
    train, holdout = _split(data, settings)
    history = np.array([objective(profile.nominal, train)[0]])
    if progress:
        progress("identifiability", 0, float(history[0]))
    held, scale_held_by, free = _free_set(train, profile, lengths, settings.weak_std_mm)
    model = ResidualModel(train, lengths, base=profile.nominal.copy(), free=free)
    notes = screening.notes()  # first: what was left out is read before what was made of the rest
    z, history = _fit(model, profile, settings, history, notes, progress, cancel)
    if progress:
        progress("validation", 0, float(history[-1]))
    before, after = _validate(profile.nominal, model.full(z)[0], train, holdout, lengths, notes)
    refines = settings.algorithm in _REFINED
    if refines and holdout is not None:
        model, z = _refit(model, z, data, holdout, profile, after["train"], notes, progress)
    x, written, precision = _written(model, z, data, profile.nominal)
    _closing_notes(notes, profile, x, free, scale_held_by, refines)
    return Identification(
        parameters=x,
        algorithm=settings.algorithm,
        free=[NAMES[i] for i in free],
        held=[NAMES[i] for i in held],
        scale_held_by=scale_held_by,
        train_poses=len(train),
        holdout_poses=len(data) - len(train),
        before=before,
        after=after,
        written=written,
        precision=precision,
        accuracy=predict_from_data(
            profile, x, data, lengths=lengths, free=list(free), coverage=settings.coverage
        ),
        history=history,
        time_s=time.perf_counter() - start,
        data_sha256=data_sha256,
        screening=screening,
        notes=notes,
    )


def _split(data: PoseData, settings: IdentifySettings) -> tuple[PoseData, PoseData | None]:
    """Step 1: the training poses and the held-out poses (None when none are held out)."""
    train_idx, hold_idx = split_holdout(data, settings.holdout_fraction, settings.seed)
    return data.subset(train_idx), data.subset(hold_idx) if len(hold_idx) else None


def _screen(
    data: PoseData,
    profile: ArmProfile,
    lengths: tuple[LengthReference, ...],
    settings: IdentifySettings,
) -> tuple[Screening, PoseData]:
    """Step 0: the screening, and the kept poses (their counts checked before and after)."""
    check_pose_counts(seat_counts(data), settings.holdout_fraction)
    screening = screen_poses(
        data, profile, lengths, lambda d: _free(d, profile, lengths, settings.weak_std_mm)
    )
    data = data.subset(screening.kept)
    check_pose_counts(seat_counts(data), settings.holdout_fraction)
    return screening, data


def _free_set(
    train: PoseData, profile: ArmProfile, lengths: tuple[LengthReference, ...], weak_std_mm: float
) -> tuple[list[int], str | None, np.ndarray]:
    """Step 2: the held parameters, the length holding the scale, and the free indices, refused
    when too few directions or too few residuals per parameter are left."""
    held, scale_held_by = _choose_free(train, profile, lengths, weak_std_mm)
    free = np.array([i for i in range(27) if i not in held])
    _check_redundancy(train, free)
    return held, scale_held_by, free


def _fit(
    model: ResidualModel,
    profile: ArmProfile,
    settings: IdentifySettings,
    history: np.ndarray,
    notes: list[str],
    progress: Callable[[str, int, float], None] | None,
    cancel: threading.Event | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Step 3: the free parameters the algorithm finds on the training poses, and the history
    (``history`` unchanged when no swarm runs)."""
    algo = settings.algorithm
    z = profile.nominal[model.free]
    if algo in ("mcso", "cso", "mcso+lm"):
        swarm = _run_swarm(
            _swarm_model(model, settings.seed, notes),
            profile,
            "cso" if algo == "cso" else "mcso",
            settings,
            progress,
            cancel,
        )
        history = swarm.history
        z = swarm.x
    if algo in _REFINED:
        if progress:
            progress("least squares", 0, float(history[-1]))
        z = fit_least_squares(model, z).x
    return z, history


def _swarm_model(model: ResidualModel, seed: int, notes: list[str]) -> ResidualModel:
    """The swarm's model: on at most 200 representative training poses per seat, said in a note
    when that leaves poses out."""
    train = model.data
    few = representative(train, SWARM_POSES_PER_SEAT, seed)
    if len(few) < len(train):
        notes.append(
            f"the swarm ran on {len(few)} representative training poses (at most "
            f"{SWARM_POSES_PER_SEAT} per seat, farthest apart in joint space); least squares "
            "and every figure on all poses"
        )
    return ResidualModel(train.subset(few), model.lengths, base=model.base, free=model.free)


def _validate(
    nominal: np.ndarray,
    x_train: np.ndarray,
    train: PoseData,
    holdout: PoseData | None,
    lengths: tuple[LengthReference, ...],
    notes: list[str],
) -> tuple[dict[str, Evaluation], dict[str, Evaluation]]:
    """Step 4's first figures: nominal and the training fit on the training and held-out poses;
    refused when the fit is no better than nominal on the held-out poses."""
    before = _evaluate(nominal, train, holdout, lengths)
    after = _evaluate(x_train, train, holdout, lengths)
    if holdout is None:
        notes.append("no poses held out: the result is not validated")
    elif after["holdout"].objective_mm >= before["holdout"].objective_mm:
        shown_after = f"{after['holdout'].objective_mm:.4f}"
        shown_before = f"{before['holdout'].objective_mm:.4f}"
        # compared as printed: "worse than (2.6216 vs 2.6216)" read as a contradiction
        worse = "worse than" if float(shown_after) > float(shown_before) else "no better than"
        raise IdentificationError(
            f"the fit is {worse} nominal on held-out poses "
            f"(F {shown_after} mm after vs {shown_before} mm before): collect more poses, "
            "spread over the whole joint range, in more than one seat"
        )
    return before, after


def _refit(
    model: ResidualModel,
    z: np.ndarray,
    data: PoseData,
    holdout: PoseData,
    profile: ArmProfile,
    train_fit: Evaluation,
    notes: list[str],
    progress: Callable[[str, int, float], None] | None,
) -> tuple[ResidualModel, np.ndarray]:
    """Validated: let every captured pose count, by least squares from the validated solution
    ``z`` of ``model``; the model on all poses and its free parameters."""
    if progress:
        progress("refit", 0, train_fit.objective_mm)
    model = ResidualModel(data, model.lengths, base=profile.nominal.copy(), free=model.free)
    z = fit_least_squares(model, z).x
    notes.append(
        f"validated on {len(holdout)} held-out poses, then refit by least squares on all "
        f"{len(data)} poses (the parameters written)"
    )
    return model, z


def _written(
    model: ResidualModel, z: np.ndarray, data: PoseData, nominal: np.ndarray
) -> tuple[np.ndarray, dict[str, Evaluation], Uncertainty]:
    """Step 4 for the parameters written, ``z`` of ``model``: all 27, nominal and they on all
    poses, and their precision, refused when the residuals contradict the model
    (:func:`armcal.calib.plausibility.check_consistency`)."""
    x = model.full(z)[0]
    written = {
        "before": evaluation(nominal, data, model.lengths),
        "after": evaluation(x, data, model.lengths),
    }
    jac, residuals = model.jacobian(z), model.residuals(z)
    check_consistency(model, z, jac, residuals)
    return x, written, uncertainty(jac, residuals, list(model.free), 3 * len(model.data.seat_names))


def _closing_notes(
    notes: list[str],
    profile: ArmProfile,
    x: np.ndarray,
    free: np.ndarray,
    scale_held_by: str | None,
    refines: bool,
) -> None:
    """The notes on the written result: the held scale, a swarm's unrefined minimum, and
    parameters far outside the profile's bounds."""
    if scale_held_by:
        notes.append(
            f"no length reference: the scale is held by fixing {scale_held_by} at nominal; "
            "give --length A-B=MM (a bar between two seats) to identify it"
        )
    if not refines:
        notes.append(
            "the predicted accuracy is that of the least-squares minimum; the swarm alone stops "
            "short of it, so the errors away from the seats are larger (use mcso+lm)"
        )
    outside = check_parameter_bounds(x, profile, free)
    if outside:
        notes.append(outside)


def _check_redundancy(train: PoseData, free: np.ndarray) -> None:
    if len(free) < MIN_SEEN:
        raise IdentificationError(
            f"the poses show only {len(free)} parameter directions (at least {MIN_SEEN} needed): "
            "they are too alike; move every joint through a wide range while the probe is seated"
        )
    dof = 3 * len(train) - 3 * len(train.seat_names)
    if dof < MIN_REDUNDANCY * len(free):
        need = (MIN_REDUNDANCY * len(free)) // 3 + len(train.seat_names)
        raise IdentificationError(
            f"too few poses: {len(train)} training poses for {len(free)} parameters; "
            f"capture at least {need} (more is better)"
        )


def _choose_free(
    train: PoseData, profile: ArmProfile, lengths: tuple[LengthReference, ...], weak_std_mm: float
) -> tuple[list[int], str | None]:
    """Held parameter indices, and the length that holds the scale (None with a reference)."""
    held, scale_held_by = exact_held(train, profile, lengths)
    free = [i for i in range(27) if i not in held]
    # the first fit only has to get near the minimum: on the swarm's subset (all poses when a
    # seat has at most 200), judged by the Jacobian and the residuals of every pose
    few = train.subset(representative(train, SWARM_POSES_PER_SEAT, seed=0))
    first = ResidualModel(few, lengths, base=profile.nominal.copy(), free=np.array(free))
    z = fit_least_squares(first, profile.nominal[free]).x
    model = ResidualModel(train, lengths, base=profile.nominal.copy(), free=np.array(free))
    seat_points = objective_and_means(model.full(z)[0], train)[1][0]
    reach_mm = float(np.median(np.linalg.norm(seat_points, axis=1)))
    scale = np.where(IS_ANGLE[free], np.pi / 180.0 * reach_mm, 1.0)
    jac = model.jacobian(z) / scale  # per mm, or per mm-at-reach for angles
    sigma = float(np.sqrt(np.mean(model.residuals(z) ** 2)))
    s_max = float(np.linalg.svd(jac, compute_uv=False)[0])
    # a direction's 1-sigma uncertainty is sigma / s: weak when it exceeds weak_std_mm
    held += choose_held(jac, free, sigma / (weak_std_mm * s_max))
    return held, scale_held_by


def _free(
    data: PoseData, profile: ArmProfile, lengths: tuple[LengthReference, ...], weak_std_mm: float
) -> np.ndarray:
    held = _choose_free(data, profile, lengths, weak_std_mm)[0]
    return np.array([i for i in range(N_PARAMS) if i not in held])


def _run_swarm(
    model: ResidualModel,
    profile: ArmProfile,
    algorithm: str,
    settings: IdentifySettings,
    progress,
    cancel,
) -> SwarmResult:
    free = model.free

    def swarm_objective(z: np.ndarray) -> np.ndarray:
        f, means = objective_and_means(model.full(z), model.data)
        for i, j, length in model.seat_pairs:
            e = np.linalg.norm(means[:, i] - means[:, j], axis=1) - length
            f = f + np.sqrt(e * e + LENGTH_SMOOTHING_MM**2) - LENGTH_SMOOTHING_MM
        return f

    def report(iteration: int, best_f: float, _best: np.ndarray) -> None:
        progress(algorithm, iteration, best_f)

    return minimize_swarm(
        swarm_objective,
        profile.lower[free],
        profile.upper[free],
        x0=profile.nominal[free],
        algorithm=algorithm,
        settings=settings.swarm,
        seed=settings.seed,
        callback=report if progress else None,
        cancel=cancel,
    )


def _evaluate(
    x: np.ndarray, train: PoseData, holdout: PoseData | None, lengths: tuple[LengthReference, ...]
) -> dict[str, Evaluation]:
    """Evaluations of x on the training poses and, when there are any, the held-out poses."""
    out = {"train": evaluation(x, train, lengths)}
    if holdout is not None:
        out["holdout"] = evaluation(x, holdout, lengths)
    return out


def evaluation(x: np.ndarray, data: PoseData, lengths: tuple[LengthReference, ...]) -> Evaluation:
    """F, the per-seat statistics and the length errors of parameters x (27,) on ``data``."""
    model = ResidualModel(data, lengths, base=x)
    return Evaluation(
        float(objective(x, data)[0]), seat_statistics(x, data), model.length_errors(x)
    )
