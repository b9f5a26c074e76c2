"""Predicted accuracy away from the seats: the fit's parameter covariance at workspace test points.

A fit is only judged at its own seats by its residuals. How well the arm then measures elsewhere
depends on how well the data pinned the parameter combinations other places read differently, and
a linearised propagation predicts it (notes, volumetric accuracy):

- the covariance of the free parameters ``C = s^2 (J^T J)^-1`` with J the Jacobian of the fit's
  residuals (tip minus seat mean, plus the length residuals) and ``s^2`` the residual variance
  (:func:`armcal.calib.identifiability.covariance`); exact equivalences (rigid base motion, ``d6 +
  lz``, parallel-joint offsets, the scale without a length reference) are held or get no variance
  and contribute nothing, as they change no spread and no distance;
- the test points (:func:`workspace_poses`): a fixed set derived from the profile alone, the
  same for every session of an arm: in a seeded cloud of nominal tips over the joint ranges, the
  0.3 and 0.65 quantiles of horizontal reach and the 0.25, 0.5 and 0.75 quantiles of height, each
  at two azimuths (12 points, azimuth 135 degrees apart from one to the next), each reached with
  up to 12 wrist orientations (joints 4 to 6 on a grid, joints 1 to 3 solved);
- per test point, the tips' Jacobian minus its mean over the point's poses, D; per pose the 3x3
  block of ``D C D^T`` is the covariance of its deviation from the point's mean: the predicted
  parameter-induced spread (1 sigma rms over poses) and the F it implies (the median F of fixed
  normal draws of the parameter error);
- per bar between two test points, the length's variance ``g C g^T`` with g the Jacobian of the
  distance between the points' mean tips.

Headline figures are 2 sigma in um: worst and median over test points and over bars. Without a
length reference the scale is held and lengths are not calibrated: the length figures are None.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from armcal.base.errors import IdentificationError
from armcal.calib.identifiability import covariance, exact_held
from armcal.calib.inverse import POSITION_JOINTS, solve_arm_joints
from armcal.calib.kinematics import tip_points_by_axis
from armcal.calib.parameters import NAMES, index_of
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import FD_STEP, LengthReference, ResidualModel

#: Seed of the test-point construction: fixed, so every session of a profile gets the same.
TEST_SEED = 7
#: Nominal tips sampled to find the workspace, and the joint ranges they are drawn from (deg).
CLOUD_POSES = 4096
CLOUD_SPAN_DEG = np.array([180.0, 150.0, 150.0, 180.0, 120.0, 180.0])
#: Quantiles of the cloud's horizontal reach and height the test points sit at.
REACH_QUANTILES = (0.3, 0.65)
HEIGHT_QUANTILES = (0.25, 0.5, 0.75)
#: Azimuths per (reach, height), and the turn from one test point to the next (deg).
AZIMUTHS_PER_LEVEL = 2
AZIMUTH_STEP_DEG = 135.0
#: Wrist orientations tried at each test point: joints 4, 5, 6 readings (deg) on a grid.
WRIST_GRID_DEG = ((-120.0, 0.0, 120.0), (-60.0, 60.0), (-90.0, 90.0))
#: Random starts of joints 1 to 3 per wrist orientation; the first that reaches the point counts.
STARTS_PER_WRIST = 4
#: A test point reached with fewer wrist orientations than this is left out (another arm's
#: profile may make a point awkward; both shipped profiles reach every point 7 to 12 times).
MIN_POSES_PER_POINT = 4
#: Normal draws of the parameter error from which the implied F is taken (fixed seed).
F_DRAWS = 256
#: Newton steps refining the cached nominal poses for the arm being judged (they start within
#: a mm of the point: quadratic convergence reaches 1e-9 mm in three or four).
REFINE_ITERATIONS = 6


SCALE_HELD = "no length reference, the scale is held"


@dataclass(frozen=True)
class WorkspacePoses:
    """The test points of a profile (M, 3) mm, and poses reaching them: readings (K, 6) deg
    of the nominal arm, each with the index of its point (K,), and the three joints solved for
    the tip position (those of :data:`armcal.calib.inverse.POSITION_JOINTS` that reached most)."""

    points_mm: np.ndarray
    readings_deg: np.ndarray
    point_index: np.ndarray
    joints: tuple[int, int, int]

    @property
    def bars(self) -> np.ndarray:
        """(B, 2) indices of every pair of test points: the bars whose lengths are predicted."""
        return np.array(list(itertools.combinations(range(len(self.points_mm)), 2)))


_WORKSPACE_POSES: dict[bytes, WorkspacePoses] = {}


def workspace_poses(profile: ArmProfile) -> WorkspacePoses:
    """The profile's test points and the nominal arm's poses reaching them (cached per
    profile: a few hundred ms the first time)."""
    key = profile.nominal.tobytes()
    if key not in _WORKSPACE_POSES:
        _WORKSPACE_POSES[key] = _build_workspace_poses(profile.nominal)
    return _WORKSPACE_POSES[key]


def _build_workspace_poses(nominal: np.ndarray) -> WorkspacePoses:
    rng = np.random.default_rng(TEST_SEED)
    cloud = tip_points_by_axis(nominal, rng.uniform(-1.0, 1.0, (CLOUD_POSES, 6)) * CLOUD_SPAN_DEG)
    radius = np.hypot(cloud[0, 0], cloud[0, 1])
    levels = itertools.product(
        np.quantile(radius, REACH_QUANTILES), np.quantile(cloud[0, 2], HEIGHT_QUANTILES)
    )
    cyl = [(r, z) for r, z in levels for _ in range(AZIMUTHS_PER_LEVEL)]
    phi = np.deg2rad(AZIMUTH_STEP_DEG * np.arange(len(cyl)))
    points = np.array(
        [(r * np.cos(p), r * np.sin(p), z) for (r, z), p in zip(cyl, phi, strict=True)]
    )
    wrists = np.array(list(itertools.product(*WRIST_GRID_DEG)))
    m, w, s = len(points), len(wrists), STARTS_PER_WRIST
    start = np.empty((m, w, s, 6))
    start[..., :3] = rng.uniform(-1.0, 1.0, (m, w, s, 3)) * CLOUD_SPAN_DEG[:3]
    start[..., 3:] = wrists[None, :, None, :]
    targets = np.broadcast_to(points[:, None, None, :], (m, w, s, 3))
    tries = [
        solve_arm_joints(nominal, targets.reshape(-1, 3), start.reshape(-1, 6), joints)
        for joints in POSITION_JOINTS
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
    return WorkspacePoses(points[usable], pick[keep], index[keep], POSITION_JOINTS[best])


@dataclass(frozen=True)
class AccuracyPrediction:
    """Predicted parameter-induced errors at the profile's test points.

    Headline figures are 2 sigma in um; the ``*_length_um`` ones are None when the scale is held
    (no length reference: lengths are not calibrated). Per-point arrays follow ``points_mm``;
    per-bar arrays follow ``bars`` (pairs of point indices).
    """

    worst_point_um: float
    median_point_um: float
    worst_length_um: float | None
    median_length_um: float | None
    scale_held: bool
    points_mm: np.ndarray
    #: 1 sigma rms over a point's poses of the tip's deviation from their mean (um).
    point_sigma_um: np.ndarray
    #: The F (mean E + 3 std E over the point's poses) that spread implies, median of draws (um).
    point_f_um: np.ndarray
    bars: np.ndarray
    #: 1 sigma of each bar's length (um); None when the scale is held.
    length_sigma_um: np.ndarray | None
    #: Residual (noise) sigma per tip coordinate the covariance was scaled with (mm).
    noise_mm: float
    free: list[str]

    def headline(self) -> str:
        """One line for a summary: the headline figures, or why the lengths have none."""
        points = (
            f"predicted at {len(self.points_mm)} workspace test points (2 sigma): point error "
            f"worst {self.worst_point_um:.1f} um, median {self.median_point_um:.1f} um"
        )
        if self.worst_length_um is None or self.median_length_um is None:
            return f"{points}; lengths not calibrated ({SCALE_HELD})"
        return (
            f"{points}; length error worst {self.worst_length_um:.1f} um, "
            f"median {self.median_length_um:.1f} um"
        )

    def file_table(self) -> dict:
        """The headline figures as the parameter file's ``[identification.predicted_accuracy]``
        (TOML has no null: without a length reference, ``lengths`` says why instead)."""
        table: dict[str, object] = {
            "test_points": len(self.points_mm),
            "worst_point_2sigma_um": self.worst_point_um,
            "median_point_2sigma_um": self.median_point_um,
            "scale_held": self.scale_held,
        }
        if self.worst_length_um is None:
            table["lengths"] = f"not calibrated: {SCALE_HELD}"
        else:
            table["worst_length_2sigma_um"] = self.worst_length_um
            table["median_length_2sigma_um"] = self.median_length_um
        return table

    def to_dict(self) -> dict:
        lengths = self.length_sigma_um
        return {
            "worst_point_um": self.worst_point_um,
            "median_point_um": self.median_point_um,
            "worst_length_um": self.worst_length_um,
            "median_length_um": self.median_length_um,
            "scale_held": self.scale_held,
            "noise_mm": self.noise_mm,
            "free": self.free,
            "points_mm": self.points_mm.tolist(),
            "point_sigma_um": self.point_sigma_um.tolist(),
            "point_f_um": self.point_f_um.tolist(),
            "bars": self.bars.tolist(),
            "length_sigma_um": None if lengths is None else lengths.tolist(),
        }


def predict_from_data(
    profile: ArmProfile,
    params: np.ndarray,
    data: PoseData,
    *,
    lengths: tuple[LengthReference, ...] = (),
    free: Sequence[str | int] | None = None,
    noise_mm: float | None = None,
) -> AccuracyPrediction:
    """Predicted accuracy of parameters ``params`` (27,) fitted to ``data`` (and ``lengths``).

    ``free`` names (or indexes) the identified parameters; None finds them from the data (every
    parameter but the exact equivalences and, without a length reference, the scale).
    ``noise_mm`` is the tip noise (1 sigma per coordinate, mm); None takes the residual variance
    of ``params`` on ``data``, right when ``params`` are a fit of it.

    Raises:
        IdentificationError: fewer independent residuals than free parameters (too few poses).
        ConfigError: a length names a seat not in the data, or ``free`` an unknown parameter.
    """
    x = np.asarray(params, dtype=float)
    if free is None:
        if len(data) + len(lengths) < 27:
            raise _too_few(data)  # every direction cannot be judged
        held = exact_held(data, profile, lengths)[0]
        free_idx = np.array([i for i in range(27) if i not in held])
    else:
        free_idx = np.array([index_of(f) if isinstance(f, str) else int(f) for f in free])
    if 3 * len(data) - 3 * len(data.seat_names) + len(lengths) <= len(free_idx):
        raise _too_few(data)
    model = ResidualModel(data, lengths, base=x.copy(), free=free_idx)
    z = x[free_idx]
    cov, s2, _ = covariance(
        model.jacobian(z), model.residuals(z), 3 * len(data.seat_names), noise_mm
    )
    return propagate(profile, x, free_idx, cov, scale_held=not lengths, noise_mm=float(np.sqrt(s2)))


def _too_few(data: PoseData) -> IdentificationError:
    return IdentificationError(
        f"too few poses to predict the accuracy: {len(data)} in {len(data.seat_names)} seat(s) "
        "give fewer independent residuals than there are parameters to judge; capture more"
    )


def propagate(
    profile: ArmProfile,
    params: np.ndarray,
    free: np.ndarray,
    cov: np.ndarray,
    *,
    scale_held: bool,
    noise_mm: float,
) -> AccuracyPrediction:
    """The covariance ``cov`` of the ``free`` parameters (indices) of ``params`` (27,) carried to
    the profile's test points: see the module docstring."""
    return TestPoints.at(profile, params, free, scale_held=scale_held).predict(cov, noise_mm)


@dataclass(frozen=True)
class TestPoints:
    """The test points' Jacobians at one fit (``params``, ``free``): every covariance of that
    fit is then carried to them by :meth:`predict` in a few matrix products, without solving
    the test poses again (a guide's what-ifs share one fit)."""

    free: np.ndarray
    #: Per test pose, the tip's Jacobian minus its point's mean (K, 3, n).
    dev: np.ndarray
    #: Test pose k belongs to point m (K, M); poses per point (M,).
    onehot: np.ndarray
    count: np.ndarray
    points_mm: np.ndarray
    bars: np.ndarray
    #: Per bar, the Jacobian of its length (B, n); None with the scale held.
    length_jac: np.ndarray | None

    @classmethod
    def at(
        cls, profile: ArmProfile, params: np.ndarray, free: np.ndarray, *, scale_held: bool
    ) -> TestPoints:
        tp = workspace_poses(profile)
        readings = poses_reaching(params, tp)
        jac = tip_jacobian(params, free, readings)
        m = len(tp.points_mm)
        onehot = tp.point_index[:, None] == np.arange(m)  # (K, M)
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
        dev = jac - mean_jac[tp.point_index]
        return cls(free, dev, onehot, count, tp.points_mm, bars, length_jac)

    def worst_um(self, cov: np.ndarray) -> float:
        """The larger of the worst point and worst length errors (um, 2 sigma) of ``cov``: what
        a what-if needs of :meth:`predict`, without the rest."""
        _, sigma_um, length_sigma = self._spread(cov)
        return float(2 * max(sigma_um.max(), 0.0 if length_sigma is None else length_sigma.max()))

    def _spread(self, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Per test pose the deviation per unit normal parameter draw (K, 3, n), per point the
        1 sigma spread (um), per bar the length's 1 sigma (um; None with the scale held)."""
        root = _sqrt_psd(cov)  # cov = root @ root.T
        a = self.dev @ root
        per_pose_var = np.sum(a * a, axis=(1, 2))  # mm^2
        sigma_um = 1000.0 * np.sqrt((self.onehot.T @ per_pose_var) / self.count)
        length_sigma = None
        if self.length_jac is not None:
            length_sigma = 1000.0 * np.linalg.norm(self.length_jac @ root, axis=1)
        return a, sigma_um, length_sigma

    def predict(self, cov: np.ndarray, noise_mm: float) -> AccuracyPrediction:
        """The prediction of a fit whose free parameters have covariance ``cov``."""
        a, sigma_um, length_sigma = self._spread(cov)
        draws = np.random.default_rng(TEST_SEED).standard_normal((len(self.free), F_DRAWS))
        e = np.linalg.norm(a @ draws, axis=1)  # (K, draws) mm
        f_um = 1000.0 * np.array([_f_of(e[self.onehot[:, i]]) for i in range(len(self.count))])
        return AccuracyPrediction(
            worst_point_um=float(2 * sigma_um.max()),
            median_point_um=float(2 * np.median(sigma_um)),
            worst_length_um=None if length_sigma is None else float(2 * length_sigma.max()),
            median_length_um=None if length_sigma is None else float(2 * np.median(length_sigma)),
            scale_held=self.length_jac is None,
            points_mm=self.points_mm,
            point_sigma_um=sigma_um,
            point_f_um=f_um,
            bars=self.bars,
            length_sigma_um=length_sigma,
            noise_mm=noise_mm,
            free=[NAMES[i] for i in self.free],
        )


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


def poses_reaching(params: np.ndarray, tp: WorkspacePoses) -> np.ndarray:
    """Poses of arm ``params`` reaching the test points, from the nominal arm's (a few Newton
    steps); a pose that does not converge keeps the nominal readings (its Jacobian differs by
    a part in a thousand)."""
    targets = tp.points_mm[tp.point_index]
    solved = solve_arm_joints(params, targets, tp.readings_deg, tp.joints, REFINE_ITERATIONS)
    bad = np.isnan(solved).any(axis=1)
    solved[bad] = tp.readings_deg[bad]
    return solved


def _sqrt_psd(cov: np.ndarray) -> np.ndarray:
    """R with ``R R^T = cov`` for a symmetric positive semi-definite matrix."""
    w, v = np.linalg.eigh(cov)
    return v * np.sqrt(np.clip(w, 0.0, None))


def _f_of(e: np.ndarray) -> float:
    """Median over draws (columns) of F = mean(E) + 3 std(E) over poses (rows)."""
    return float(np.median(e.mean(axis=0) + 3.0 * e.std(axis=0, ddof=1)))
