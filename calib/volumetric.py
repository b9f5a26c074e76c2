"""Predicted accuracy away from the seats: upper bounds, at a stated coverage, on the errors the
fit leaves at test points spread over the working volume.

A fit is only judged at its own seats by its residuals. How well the arm then measures elsewhere
depends on how well the data pinned the parameter combinations other places read differently,
and on the parameters the data could not identify at all. The fit's error is modelled as two
independent parts (docs/volumetric.md), and its effect at the test points bounded:

- **noise**: the free parameters' covariance, the sandwich ``A+ (J^T S J) A+`` (``A = J^T J``,
  J the Jacobian of the fit's residuals: tip minus seat mean, plus the weighted length
  residuals). S is the tip noise per seat, estimated robustly from the residuals
  (:func:`seat_noise`, corrected for the degrees of freedom the fit used), and the
  poses of one cluster (near-identical readings: the same still window, a copied pose) count as
  one: their noise is taken as shared, so ten copies weigh what one does;
- **bias**: every held parameter deviates from nominal by its manufacturing tolerance
  (:attr:`armcal.calib.profile.ArmProfile.deviation_sigma`, 1 sigma) and the free ones absorb
  what they can of it (``-A+ J^T J_held``, what least squares does); an exact equivalence (rigid
  base motion, ``d6 + lz``, the parallel joints' offsets, the scale without a length reference)
  is absorbed whole and adds nothing;
- **test points** (:func:`workspace_poses`): spread over the volume the figures are claimed for
  (the arm's whole reach unless a :class:`~armcal.calib.volume.Volume` is named), each reached by
  several wrist orientations;
- per test point, fixed normal draws of both parts give the tips' deviation from their mean: the
  bound is the ``coverage`` quantile over draws of twice the rms deviation ("point error", the
  2 sigma spread of the tips) and of ``F = mean(E) + 3 std(E)``; per bar between two test
  points, the length error is normal and its bound ``z * sqrt(noise^2 + bias^2)``.

Every figure is given whole and as its noise part and its bias part (each the bound of that part
alone: they do not add). Without a length reference the scale is held and lengths are not
calibrated: the length figures are None.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtri

from armcal.base.errors import ConfigError, IdentificationError
from armcal.calib.identifiability import covariance_of_normal, exact_held
from armcal.calib.inverse import POSITION_JOINTS, solve_arm_joints
from armcal.calib.kinematics import tip_points_by_axis
from armcal.calib.outliers import CHI2_3_MEDIAN
from armcal.calib.parameters import NAMES, index_of
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import FD_STEP, LengthReference, ResidualModel
from armcal.calib.volume import COVERAGE, Volume, parse_volume

#: Seed of the test-point construction: fixed, so every session of a profile gets the same.
TEST_SEED = 7
#: Nominal tips sampled to find the workspace, and the joint ranges they are drawn from (deg).
CLOUD_POSES = 4096
CLOUD_SPAN_DEG = np.array([180.0, 150.0, 150.0, 180.0, 120.0, 180.0])
#: Wrist orientations tried at each test point: joints 4, 5, 6 readings (deg) on a grid.
WRIST_GRID_DEG = ((-120.0, 0.0, 120.0), (-60.0, 60.0), (-90.0, 90.0))
#: Random starts of joints 1 to 3 per wrist orientation; the first that reaches the point counts.
STARTS_PER_WRIST = 4
#: A test point reached with fewer wrist orientations than this is left out (another arm's
#: profile may make a point awkward; both shipped profiles reach every point 7 to 12 times).
MIN_POSES_PER_POINT = 4
#: Newton steps refining the cached nominal poses for the arm being judged (they start within
#: a mm of the point: quadratic convergence reaches 1e-9 mm in three or four).
REFINE_ITERATIONS = 6


#: The prediction method, recorded with each figure: 1 was 2 sigma of the noise alone at 12
#: points within 0.65 of the horizontal reach, with the per-point F the median of draws; 2 is
#: this module's bounds (noise and bias, over the volume).
METHOD_VERSION = 2
#: Test points: candidates picked over the volume's cloud of tips, and how many are kept.
CANDIDATES = 48
#: Candidates solved at a time, until enough are reached (the first batch chooses the joints).
CANDIDATE_BATCH = 24
TEST_POINTS = 20
#: Test points lie within this share of the outermost sampled reach (from the cloud's centre).
REACH_MARGIN = 0.97
#: Two poses of a seat whose readings all differ by less than this (deg) are one cluster.
CLUSTER_DEG = 0.02
#: Normal draws of the parameter error the point bounds are quantiles of (fixed seed); the
#: guide's what-ifs, which only rank, use fewer.
DRAWS = 1024
WHAT_IF_DRAWS = 256
#: Residuals beyond this many robust sigmas do not count toward the noise (an outlier's).
NOISE_CUT = 6.0
#: A held parameter moving no test figure by more than this (mm per sigma) is absorbed whole
#: (the rigid motions of the base reach 3e-4: finite differences at poses solved to 1e-9 mm).
ABSORBED_MM = 1e-3


SCALE_HELD = "no length reference, the scale is held"


@dataclass(frozen=True)
class WorkspacePoses:
    """The test points (M, 3) mm of a volume, and poses reaching them: readings (K, 6) deg of
    the nominal arm, each with the index of its point (K,), and the three joints solved for the
    tip position (those of :data:`armcal.calib.inverse.POSITION_JOINTS` that reached most)."""

    points_mm: np.ndarray
    readings_deg: np.ndarray
    point_index: np.ndarray
    joints: tuple[int, int, int]
    volume: Volume = field(default_factory=Volume)

    @property
    def bars(self) -> np.ndarray:
        """(B, 2) indices of every pair of test points: the bars whose lengths are predicted."""
        return np.array(list(itertools.combinations(range(len(self.points_mm)), 2)))


_WORKSPACE_POSES: dict[tuple[bytes, str], WorkspacePoses] = {}


def claimed_volume(profile: ArmProfile, volume: Volume | None = None) -> Volume:
    """``volume``, else the profile's, else the arm's whole reach."""
    if volume is not None:
        return volume
    return parse_volume(profile.volume) if profile.volume else Volume()


def workspace_poses(profile: ArmProfile, volume: Volume | None = None) -> WorkspacePoses:
    """The test points of ``volume`` (default :func:`claimed_volume`) and the nominal arm's
    poses reaching them (cached per profile and volume: about a second the first time).

    Raises:
        ConfigError: the arm reaches too little of the volume to place test points in it.
    """
    chosen = claimed_volume(profile, volume)
    key = (profile.nominal.tobytes(), chosen.text())
    if key not in _WORKSPACE_POSES:
        _WORKSPACE_POSES[key] = _build_workspace_poses(profile.nominal, chosen)
    return _WORKSPACE_POSES[key]


def spread_points(cloud: np.ndarray, count: int) -> np.ndarray:
    """``count`` points of ``cloud`` (N, 3) spread over it by farthest-point sampling, from the
    one farthest from its centre: the outermost reach first, then the gaps between."""
    centre = cloud.mean(axis=0)
    pick = [int(np.argmax(np.linalg.norm(cloud - centre, axis=1)))]
    nearest = np.linalg.norm(cloud - cloud[pick[0]], axis=1)
    for _ in range(min(count, len(cloud)) - 1):
        pick.append(int(np.argmax(nearest)))
        nearest = np.minimum(nearest, np.linalg.norm(cloud - cloud[pick[-1]], axis=1))
    return cloud[pick]


def _build_workspace_poses(nominal: np.ndarray, volume: Volume) -> WorkspacePoses:
    rng = np.random.default_rng(TEST_SEED)
    cloud = tip_points_by_axis(nominal, rng.uniform(-1.0, 1.0, (CLOUD_POSES, 6)) * CLOUD_SPAN_DEG)
    tips = cloud[0].T
    reach = np.linalg.norm(tips - tips.mean(axis=0), axis=1)
    # a margin inside the outermost reach: another arm of the profile must reach it too
    inside = tips[volume.contains(tips) & (reach <= REACH_MARGIN * reach.max())]
    if len(inside) < TEST_POINTS:
        raise ConfigError(
            f"the arm reaches too little of {volume.describe()} ({len(inside)} of {CLOUD_POSES} "
            "sampled tips) to place test points there: name a volume within its reach"
        )
    picks = spread_points(inside, CANDIDATES)
    parts: list[WorkspacePoses] = []
    joints = None
    for first in range(0, CANDIDATES, CANDIDATE_BATCH):  # most arms need only the first batch
        part = poses_for_points(nominal, picks[first : first + CANDIDATE_BATCH], rng, joints)
        parts.append(part)
        joints = part.joints
        if sum(len(p.points_mm) for p in parts) >= TEST_POINTS:
            break
    offsets = np.cumsum([0] + [len(p.points_mm) for p in parts])
    points = np.concatenate([p.points_mm for p in parts])
    if len(points) < 2:
        raise ConfigError(
            f"the arm reaches no test point of {volume.describe()} with several wrist "
            "orientations: name a volume within its reach"
        )
    index = np.concatenate([p.point_index + o for p, o in zip(parts, offsets, strict=False)])
    readings = np.concatenate([p.readings_deg for p in parts])
    keep = np.arange(min(TEST_POINTS, len(points)))
    rows = np.isin(index, keep)
    return WorkspacePoses(points[keep], readings[rows], index[rows], parts[0].joints, volume)


def poses_for_points(
    nominal: np.ndarray,
    points_mm: np.ndarray,
    rng: np.random.Generator,
    joints: tuple[int, int, int] | None = None,
) -> WorkspacePoses:
    """Poses of the arm ``nominal`` reaching each of ``points_mm`` (M, 3) with up to 12 wrist
    orientations (:data:`WRIST_GRID_DEG`, the position joints solved: ``joints``, or those of
    :data:`~armcal.calib.inverse.POSITION_JOINTS` that reach most); a point reached by fewer
    than :data:`MIN_POSES_PER_POINT` is left out, the others keep their order."""
    points = np.asarray(points_mm, dtype=float)
    wrists = np.array(list(itertools.product(*WRIST_GRID_DEG)))
    m, w, s = len(points), len(wrists), STARTS_PER_WRIST
    start = np.empty((m, w, s, 6))
    start[..., :3] = rng.uniform(-1.0, 1.0, (m, w, s, 3)) * CLOUD_SPAN_DEG[:3]
    start[..., 3:] = wrists[None, :, None, :]
    targets = np.broadcast_to(points[:, None, None, :], (m, w, s, 3))
    sets = POSITION_JOINTS if joints is None else (joints,)
    tries = [
        solve_arm_joints(nominal, targets.reshape(-1, 3), start.reshape(-1, 6), j) for j in sets
    ]
    reached = [int((~np.isnan(t).any(axis=1)).sum()) for t in tries]
    best = int(np.argmax(reached))
    solved = tries[best].reshape(m, w, s, 6)
    ok = ~np.isnan(solved).any(axis=3)  # (m, w, s)
    first = np.argmax(ok, axis=2)  # the first start that reached, per (point, wrist)
    found = ok.any(axis=2)
    pick = solved[np.arange(m)[:, None], np.arange(w)[None, :], first]  # (m, w, 6)
    usable = found.sum(axis=1) >= MIN_POSES_PER_POINT  # a spread needs several wrists
    renumber = np.cumsum(usable) - 1
    index = np.repeat(renumber[:, None], w, axis=1)
    keep = found & usable[:, None]
    return WorkspacePoses(points[usable], pick[keep], index[keep], sets[best])


@dataclass(frozen=True)
class Bounds:
    """Per test point (or bar), the bound of the whole error and of its noise and bias parts
    alone (um, at the prediction's coverage)."""

    total: np.ndarray
    noise: np.ndarray
    bias: np.ndarray

    def to_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("total", "noise", "bias")}

    def summary(self) -> dict:
        """Worst and median of the whole bound, and each part's worst."""
        return {
            "worst_um": float(self.total.max()),
            "median_um": float(np.median(self.total)),
            "worst_noise_um": float(self.noise.max()),
            "worst_bias_um": float(self.bias.max()),
        }


@dataclass(frozen=True)
class AccuracyPrediction:
    """Upper bounds, at ``coverage``, on the errors of a fit at the test points of ``volume``.

    Headline figures in um: ``*_point_um`` bound twice the rms deviation of a point's tips from
    their mean, ``*_f_um`` its F, ``*_length_um`` the length error of a bar between two test
    points (None when the scale is held: lengths are not calibrated). Per-point bounds follow
    ``points_mm``; per-bar bounds follow ``bars`` (pairs of point indices).
    """

    worst_point_um: float
    median_point_um: float
    worst_f_um: float
    median_f_um: float
    worst_length_um: float | None
    median_length_um: float | None
    scale_held: bool
    points_mm: np.ndarray
    point: Bounds
    point_f: Bounds
    bars: np.ndarray
    length: Bounds | None
    #: Tip noise per seat the covariance was scaled with (1 sigma per coordinate, mm).
    noise_by_seat_mm: dict[str, float]
    #: Poses the noise counted: clusters of near-identical readings count once.
    effective_poses: int
    free: list[str]
    #: Held parameters whose tolerance adds to the figures (the others are absorbed whole).
    biased_by: list[str]
    coverage: float = COVERAGE
    volume: Volume = field(default_factory=Volume)
    method_version: int = METHOD_VERSION

    @property
    def noise_mm(self) -> float:
        """The rms of the seats' noise (1 sigma per coordinate, mm)."""
        return float(np.sqrt(np.mean(np.square(list(self.noise_by_seat_mm.values())))))

    def headline(self) -> str:
        """One line for a summary: the headline figures, or why the lengths have none."""
        points = (
            f"predicted upper bounds ({100 * self.coverage:g} % coverage) at "
            f"{len(self.points_mm)} test points over {self.volume.describe()}: point error worst "
            f"{self.worst_point_um:.1f} um (noise {self.point.noise.max():.1f}, bias "
            f"{self.point.bias.max():.1f}), median {self.median_point_um:.1f} um; F worst "
            f"{self.worst_f_um:.1f} um"
        )
        if self.length is None or self.worst_length_um is None:
            return f"{points}; lengths not calibrated ({SCALE_HELD})"
        return (
            f"{points}; length error worst {self.worst_length_um:.1f} um (noise "
            f"{self.length.noise.max():.1f}, bias {self.length.bias.max():.1f}), median "
            f"{self.median_length_um:.1f} um"
        )

    def file_table(self) -> dict:
        """The headline figures as the parameter file's ``[identification.predicted_accuracy]``
        (TOML has no null: without a length reference, ``lengths`` says why instead)."""
        table: dict[str, object] = {
            "method_version": self.method_version,
            "coverage": self.coverage,
            "volume": self.volume.text(),
            "test_points": len(self.points_mm),
            "worst_point_bound_um": self.worst_point_um,
            "median_point_bound_um": self.median_point_um,
            "worst_point_noise_um": float(self.point.noise.max()),
            "worst_point_bias_um": float(self.point.bias.max()),
            "worst_f_bound_um": self.worst_f_um,
            "scale_held": self.scale_held,
        }
        if self.length is None:
            table["lengths"] = f"not calibrated: {SCALE_HELD}"
        else:
            table |= {
                "worst_length_bound_um": self.worst_length_um,
                "median_length_bound_um": self.median_length_um,
                "worst_length_noise_um": float(self.length.noise.max()),
                "worst_length_bias_um": float(self.length.bias.max()),
            }
        return table

    def to_dict(self) -> dict:
        return {
            "method_version": self.method_version,
            "coverage": self.coverage,
            "volume": self.volume.text(),
            "volume_text": self.volume.describe(),
            "worst_point_um": self.worst_point_um,
            "median_point_um": self.median_point_um,
            "worst_f_um": self.worst_f_um,
            "median_f_um": self.median_f_um,
            "worst_length_um": self.worst_length_um,
            "median_length_um": self.median_length_um,
            "parts": {
                "point": self.point.summary(),
                "f": self.point_f.summary(),
                "length": None if self.length is None else self.length.summary(),
            },
            "scale_held": self.scale_held,
            "noise_mm": self.noise_mm,
            "noise_by_seat_mm": self.noise_by_seat_mm,
            "effective_poses": self.effective_poses,
            "free": self.free,
            "biased_by": self.biased_by,
            "points_mm": self.points_mm.tolist(),
            "point_bound_um": self.point.to_dict(),
            "point_f_um": self.point_f.to_dict(),
            "bars": self.bars.tolist(),
            "length_bound_um": None if self.length is None else self.length.to_dict(),
        }


@dataclass(frozen=True)
class FitErrors:
    """A fit's error model: the free parameters' noise covariance (n, n) and the held
    parameters' bias, as the change of all 27 parameters per unit normal draw (27, h)."""

    cov: np.ndarray
    bias: np.ndarray
    noise_by_seat_mm: dict[str, float]
    effective_poses: int
    held: list[int]


def predict_from_data(
    profile: ArmProfile,
    params: np.ndarray,
    data: PoseData,
    *,
    lengths: tuple[LengthReference, ...] = (),
    free: Sequence[str | int] | None = None,
    noise_mm: float | None = None,
    coverage: float = COVERAGE,
    volume: Volume | None = None,
) -> AccuracyPrediction:
    """Predicted accuracy of parameters ``params`` (27,) fitted to ``data`` (and ``lengths``).

    ``free`` names (or indexes) the identified parameters; None finds them from the data (every
    parameter but the exact equivalences and, without a length reference, the scale).
    ``noise_mm`` is the tip noise (1 sigma per coordinate, mm, every seat); None estimates it per
    seat from the residuals of ``params`` on ``data``, right when ``params`` are a fit of it.

    Raises:
        IdentificationError: fewer independent residuals than free parameters (too few poses).
        ConfigError: a length names a seat not in the data, ``free`` an unknown parameter, or
            the volume holds too little of the arm's reach.
    """
    if not 0.5 <= coverage < 1.0:
        raise ConfigError(f"coverage {coverage!r}: must be at least 0.5 and below 1")
    x = np.asarray(params, dtype=float)
    if free is None:
        if len(data) + len(lengths) < 27:
            raise _too_few(data)  # every direction cannot be judged
        held = exact_held(data, profile, lengths)[0]
        free_idx = np.array([i for i in range(27) if i not in held])
    else:
        free_idx = np.array([index_of(f) if isinstance(f, str) else int(f) for f in free])
    errors = fit_errors(profile, x, data, lengths, free_idx, noise_mm)
    points = TestPoints.at(profile, x, free_idx, scale_held=not lengths, volume=volume)
    return points.predict(errors, coverage)


def fit_errors(
    profile: ArmProfile,
    x: np.ndarray,
    data: PoseData,
    lengths: tuple[LengthReference, ...],
    free: np.ndarray,
    noise_mm: float | None = None,
) -> FitErrors:
    """The error model of the fit ``x`` of ``data`` with ``free`` identified (module docstring).

    Raises:
        IdentificationError: fewer independent residuals than free parameters.
    """
    cluster = pose_clusters(data)
    n_eff = int(cluster.max()) + 1
    seats = len(data.seat_names)
    dof = 3 * n_eff - 3 * seats + len(lengths) - len(free)
    if dof <= 0:
        raise _too_few(data)
    model = ResidualModel(data, lengths, base=x.copy(), free=free)
    z = x[free]
    jac, r = model.jacobian(z), model.residuals(z)
    n = len(data)
    if noise_mm is None:
        e2 = np.sum(r[: 3 * n].reshape(n, 3) ** 2, axis=1)
        # the fit leaves fewer degrees of freedom than components: scale the estimate up
        inflate = (3 * n_eff + len(lengths)) / dof
        sigma = np.array([seat_noise(e2[data.seat_index == c]) for c in range(seats)])
        sigma *= np.sqrt(inflate)
    else:
        sigma = np.full(seats, float(noise_mm))
    pose_jac = jac[: 3 * n].reshape(n, 3, -1) * sigma[data.seat_index][:, None, None]
    summed = np.zeros((n_eff, 3, jac.shape[1]))
    np.add.at(summed, cluster, pose_jac)  # a cluster's noise is shared: its rows add
    meat = np.einsum("kan,kam->nm", summed, summed)
    for (i, j, _), row in zip(model.seat_pairs, jac[3 * n :], strict=True):
        meat += 0.5 * (sigma[i] ** 2 + sigma[j] ** 2) * np.outer(row, row)
    a_plus = covariance_of_normal(jac.T @ jac, 1.0)[0]
    cov = a_plus @ meat @ a_plus
    held = [i for i in range(27) if i not in set(free.tolist())]
    bias = np.zeros((27, len(held)))
    if held:
        held_jac = ResidualModel(data, lengths, base=x.copy(), free=np.array(held)).jacobian(
            x[held]
        )
        bias[free] = -a_plus @ (jac.T @ held_jac)  # what least squares absorbs
        bias[held, np.arange(len(held))] = 1.0
        bias *= profile.deviation_sigma[held][None, :]
    names = data.seat_names
    return FitErrors(cov, bias, dict(zip(names, sigma.tolist(), strict=True)), n_eff, held)


def seat_noise(e2: np.ndarray) -> float:
    """Per-axis tip noise (mm) of one seat from its poses' squared residuals ``e2``: the mean
    of those within :data:`NOISE_CUT` robust sigmas (``median / 2.366``, the chi-square median),
    so that an outlier cannot inflate it; the median alone reads low when the tip noise is not
    the same along every axis (encoder noise is not), by 5 to 15 % on simulated arms."""
    robust = np.median(e2) / CHI2_3_MEDIAN
    kept = e2[e2 <= NOISE_CUT**2 * robust]
    return float(np.sqrt(kept.mean() / 3.0))


def pose_clusters(data: PoseData) -> np.ndarray:
    """(N,) cluster number of each pose: poses of one seat whose readings agree within
    :data:`CLUSTER_DEG` on every joint (a grid cell: the same still window, a copy) share one."""
    cells = np.floor(data.readings_deg / CLUSTER_DEG).astype(np.int64)
    keys = np.concatenate([data.seat_index[:, None], cells], axis=1)
    return np.unique(keys, axis=0, return_inverse=True)[1].reshape(-1)


def _too_few(data: PoseData) -> IdentificationError:
    return IdentificationError(
        f"too few poses to predict the accuracy: {len(data)} in {len(data.seat_names)} seat(s) "
        "give fewer independent residuals than there are parameters to judge (poses with "
        "near-identical readings count once); capture more"
    )


@dataclass(frozen=True)
class TestPoints:
    """The test points' Jacobians at one fit (``params``, ``free``): every error model of that
    fit is then carried to them by :meth:`predict` in a few matrix products, without solving
    the test poses again (a guide's what-ifs share one fit)."""

    free: np.ndarray
    #: Per test pose, the tip's Jacobian by all 27 parameters minus its point's mean (K, 3, 27).
    dev: np.ndarray
    #: Test pose k belongs to point m (K, M); poses per point (M,).
    onehot: np.ndarray
    count: np.ndarray
    points_mm: np.ndarray
    bars: np.ndarray
    #: Per bar, the Jacobian of its length by all 27 parameters (B, 27); None with the scale held.
    length_jac: np.ndarray | None
    volume: Volume

    @classmethod
    def at(
        cls,
        profile: ArmProfile,
        params: np.ndarray,
        free: np.ndarray,
        *,
        scale_held: bool,
        volume: Volume | None = None,
        poses: WorkspacePoses | None = None,
    ) -> TestPoints:
        """The test points of ``volume`` (or the given ``poses``: any points) for the fit."""
        tp = workspace_poses(profile, volume) if poses is None else poses
        readings, use = poses_reaching(params, tp)
        jac = tip_jacobian(params, np.arange(27), readings)
        m = len(tp.points_mm)
        onehot = (tp.point_index[:, None] == np.arange(m)) & use[:, None]  # (K, M)
        count = onehot.sum(axis=0)
        mean_jac = np.einsum("km,kan->man", onehot, jac) / count[:, None, None]
        bars = tp.bars
        length_jac = None
        if not scale_held:
            ends = tip_points_by_axis(params, readings)[0].T  # (K, 3)
            centre = (onehot.T @ ends) / count[:, None]
            u = centre[bars[:, 1]] - centre[bars[:, 0]]
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            length_jac = np.einsum("ba,ban->bn", u, mean_jac[bars[:, 1]] - mean_jac[bars[:, 0]])
        dev = (jac - mean_jac[tp.point_index]) * use[:, None, None]
        return cls(free, dev, onehot, count, tp.points_mm, bars, length_jac, tp.volume)

    def _generators(self, errors: FitErrors) -> tuple[np.ndarray, np.ndarray]:
        """(27, n) and (27, h): all parameters' error per unit normal draw, noise and bias."""
        noise = np.zeros((27, len(self.free)))
        noise[self.free] = _sqrt_psd(errors.cov)
        return noise, errors.bias

    def _point_draws(self, gen: np.ndarray, draws: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Per point and draw (M, D) twice the rms deviation and the F of the tips (um)."""
        if gen.shape[1] == 0:
            zero = np.zeros((len(self.count), draws))
            return zero, zero
        z = np.random.default_rng(seed).standard_normal((gen.shape[1], draws))
        k = len(self.dev)
        d = ((self.dev.reshape(3 * k, 27) @ gen) @ z).reshape(k, 3, draws)  # one 2-D product
        e2 = np.einsum("kad,kad->kd", d, d)  # (K, D) mm^2
        e = np.sqrt(e2)
        weights = self.onehot.T.astype(float)
        total = weights @ e
        square = weights @ e2
        mean = total / self.count[:, None]
        var = np.clip(square - self.count[:, None] * mean**2, 0.0, None) / (self.count - 1)[:, None]
        rms = np.sqrt(square / self.count[:, None])
        return 2000.0 * rms, 1000.0 * (mean + 3.0 * np.sqrt(var))

    def worst_um(self, errors: FitErrors, coverage: float = COVERAGE) -> float:
        """The larger of the worst point and worst length bounds (um) of ``errors``: what a
        what-if needs of :meth:`predict`, with fewer draws and without the parts."""
        noise, bias = self._generators(errors)
        gen = np.concatenate([noise, bias], axis=1)
        rms, _ = self._point_draws(gen, WHAT_IF_DRAWS, TEST_SEED)
        worst = float(np.quantile(rms, coverage, axis=1).max())
        if self.length_jac is not None:
            z = _normal_quantile(coverage)
            lengths = np.linalg.norm(self.length_jac @ gen, axis=1)
            worst = max(worst, 1000.0 * z * float(lengths.max()))
        return worst

    def predict(self, errors: FitErrors, coverage: float = COVERAGE) -> AccuracyPrediction:
        """The bounds of a fit with error model ``errors``."""
        noise, bias = self._generators(errors)
        both = np.concatenate([noise, bias], axis=1)
        parts = []
        for k, gen in enumerate((both, noise, bias)):
            # the whole uses its own draws: the same as the parts' would tie them together
            rms, f = self._point_draws(gen, DRAWS, TEST_SEED + k)
            parts.append((np.quantile(rms, coverage, axis=1), np.quantile(f, coverage, axis=1)))
        # the whole from its own draws can come out below one of its parts (sampling noise of
        # the draws): a bound that reads below its own noise part is optimistic, so the whole is
        # at least its larger part
        whole = [np.maximum.reduce([part[i] for part in parts]) for i in (0, 1)]
        point = Bounds(whole[0], parts[1][0], parts[2][0])
        point_f = Bounds(whole[1], parts[1][1], parts[2][1])
        length = None
        if self.length_jac is not None:
            z = 1000.0 * _normal_quantile(coverage)
            sd = [np.linalg.norm(self.length_jac @ g, axis=1) for g in (both, noise, bias)]
            length = Bounds(*(z * s for s in sd))
        effect = np.abs(self.dev @ bias).max(axis=(0, 1)) if errors.held else np.zeros(0)
        if errors.held and self.length_jac is not None:
            effect = np.maximum(effect, np.abs(self.length_jac @ bias).max(axis=0))
        biased = [NAMES[i] for i, e in zip(errors.held, effect, strict=True) if e > ABSORBED_MM]
        return AccuracyPrediction(
            worst_point_um=float(point.total.max()),
            median_point_um=float(np.median(point.total)),
            worst_f_um=float(point_f.total.max()),
            median_f_um=float(np.median(point_f.total)),
            worst_length_um=None if length is None else float(length.total.max()),
            median_length_um=None if length is None else float(np.median(length.total)),
            scale_held=self.length_jac is None,
            points_mm=self.points_mm,
            point=point,
            point_f=point_f,
            bars=self.bars,
            length=length,
            noise_by_seat_mm=errors.noise_by_seat_mm,
            effective_poses=errors.effective_poses,
            free=[NAMES[i] for i in self.free],
            biased_by=biased,
            coverage=coverage,
            volume=self.volume,
        )


def _normal_quantile(coverage: float) -> float:
    """z with P(|N(0, 1)| <= z) = coverage."""
    return float(ndtri(0.5 + coverage / 2.0))


def tip_jacobian(params: np.ndarray, free: np.ndarray, readings_deg: np.ndarray) -> np.ndarray:
    """(K, 3, n) central-difference Jacobian of the tips of ``readings_deg`` (K, 6) by the
    ``free`` parameters of ``params`` (27,), in one batched kinematics call."""
    n = len(free)
    steps = np.eye(n) * FD_STEP
    batch = np.repeat(params[None, :], 2 * n, axis=0)
    batch[:, free] += np.concatenate([steps, -steps])
    tips = tip_points_by_axis(batch, readings_deg)  # (2n, 3, K)
    return ((tips[:n] - tips[n:]) / (2 * FD_STEP)).transpose(2, 1, 0)


def normal_matrix(
    tip_jac: np.ndarray,
    tips_mm: np.ndarray,
    seat_index: np.ndarray,
    pairs: Sequence[tuple[int, int]],
) -> np.ndarray:
    """``J^T J`` of a fit's residuals (:class:`~armcal.calib.residuals.ResidualModel`'s: each
    tip minus its seat's mean, and a weighted residual per bar between seats ``pairs``) from
    the tips' Jacobians (K, 3, n) and the tips (K, 3): poses added to a seat add rows here,
    with no Jacobian of the others again (the guide's what-ifs)."""
    onehot = seat_index[:, None] == np.arange(int(seat_index.max()) + 1)  # (K, C)
    counts = onehot.sum(axis=0)
    mean_jac = np.einsum("kc,kan->can", onehot, tip_jac) / counts[:, None, None]
    dev = (tip_jac - mean_jac[seat_index]).reshape(-1, tip_jac.shape[2])
    normal = dev.T @ dev
    means = (onehot.T @ tips_mm) / counts[:, None]
    for i, j in pairs:
        u = means[i] - means[j]
        weight = 1.0 / np.sqrt(1.0 / counts[i] + 1.0 / counts[j])
        g = weight * (u / np.linalg.norm(u)) @ (mean_jac[i] - mean_jac[j])
        normal += np.outer(g, g)
    return normal


def poses_reaching(params: np.ndarray, tp: WorkspacePoses) -> tuple[np.ndarray, np.ndarray]:
    """Poses of arm ``params`` reaching the test points, from the nominal arm's (a few Newton
    steps), and which to use (K,): a pose that does not converge is left out (near the edge of
    the reach its tip can lie mm from the point, and a base rotation would then seem to spread
    the point), unless fewer than two of its point's converge: then the point keeps all its
    nominal readings."""
    targets = tp.points_mm[tp.point_index]
    solved = solve_arm_joints(params, targets, tp.readings_deg, tp.joints, REFINE_ITERATIONS)
    ok = ~np.isnan(solved).any(axis=1)
    solved[~ok] = tp.readings_deg[~ok]
    short = np.bincount(tp.point_index, weights=ok, minlength=len(tp.points_mm)) < 2
    return solved, ok | short[tp.point_index]


def _sqrt_psd(cov: np.ndarray) -> np.ndarray:
    """R with ``R R^T = cov`` for a symmetric positive semi-definite matrix."""
    w, v = np.linalg.eigh(cov)
    return v * np.sqrt(np.clip(w, 0.0, None))
