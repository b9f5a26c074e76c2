"""Stacked residuals of a cone capture, and their Jacobian, for least squares and identifiability.

The residuals are every pose's deviation from its seat's mean tip, ``p_k - mean(p)`` (3 per
pose, mm), followed by one residual per length reference: the distance between two seats' mean
tips minus the reference length (mm), weighted by ``1 / sqrt(1/n_i + 1/n_j)`` (n the seats' pose
counts). A mean of n tips is sqrt(n) times less noisy than one tip, so the weight gives every
residual the same noise: ``s^2 (J^T J)^-1`` is then the covariance of the fit (unweighted, it
overstated the scale's variance, and the lengths :mod:`armcal.calib.volumetric` predicted came out
several to 30 times the actual errors), and several references are weighed against the spreads
as their noise deserves. All of it is batched: the finite-difference Jacobian is one kinematics
call for 2 x (free parameters) parameter sets.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from armcal.base.errors import ConfigError
from armcal.calib.kinematics import tip_points_by_axis
from armcal.calib.objective import _seat_means
from armcal.calib.posedata import PoseData

#: Central-difference steps: 1e-5 mm for lengths, 1e-5 degree for angles.
FD_STEP = 1e-5


@dataclass(frozen=True)
class LengthReference:
    """Seats ``first`` and ``second`` are ``length_mm`` apart (a bar, a ball bar)."""

    first: str
    second: str
    length_mm: float

    def label(self) -> str:
        return f"{self.first}-{self.second}"


@dataclass
class ResidualModel:
    """Residuals of ``data`` and ``lengths`` as a function of the free parameters only.

    ``base`` (27,) holds every parameter's value; ``free`` indexes the ones that vary.
    """

    data: PoseData
    lengths: tuple[LengthReference, ...]
    base: np.ndarray
    free: np.ndarray = field(default_factory=lambda: np.arange(27))

    def __post_init__(self) -> None:
        names = self.data.seat_names
        #: Per length reference: (seat index, seat index, length in mm), seats as in seat_names.
        self.seat_pairs: list[tuple[int, int, float]] = []
        for ref in self.lengths:
            for seat in (ref.first, ref.second):
                if seat not in names:
                    raise ConfigError(
                        f"length {ref.label()} names seat {seat!r}, which is not in the data "
                        f"(seats: {', '.join(names)})"
                    )
            self.seat_pairs.append((names.index(ref.first), names.index(ref.second), ref.length_mm))
        counts = np.bincount(self.data.seat_index, minlength=len(names))
        #: Weight of each length residual (see the module docstring).
        self.length_weights = np.array(
            [1.0 / np.sqrt(1.0 / counts[i] + 1.0 / counts[j]) for i, j, _ in self.seat_pairs]
        )

    def full(self, z: np.ndarray) -> np.ndarray:
        """(P, 27) parameter sets from (P, n_free) or (n_free,) free values."""
        z = np.atleast_2d(z)
        x = np.repeat(self.base[None, :], z.shape[0], axis=0)
        x[:, self.free] = z
        return x

    def residuals_batch(self, x: np.ndarray) -> np.ndarray:
        """(P, m) residuals of full parameter sets (P, 27)."""
        tips = tip_points_by_axis(x, self.data.pose_set)  # (P, 3, N)
        means = _seat_means(tips, self.data)  # (P, 3, C)
        dev = (tips - means[:, :, self.data.seat_index]).transpose(0, 2, 1)
        parts = [dev.reshape(x.shape[0], -1)]
        for (i, j, length), weight in zip(self.seat_pairs, self.length_weights, strict=True):
            dist = np.linalg.norm(means[:, :, i] - means[:, :, j], axis=1)
            parts.append(weight * (dist - length)[:, None])
        return np.concatenate(parts, axis=1)

    def residuals(self, z: np.ndarray) -> np.ndarray:
        return self.residuals_batch(self.full(z))[0]

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        """(m, n_free) central-difference Jacobian, all perturbed sets in one batched call."""
        n = len(self.free)
        steps = np.eye(n) * FD_STEP
        batch = self.full(np.concatenate([z + steps, z - steps]))
        r = self.residuals_batch(batch)
        return ((r[:n] - r[n:]) / (2 * FD_STEP)).T

    def distance_jacobian(self, z: np.ndarray) -> np.ndarray:
        """(N + lengths, n_free) Jacobian of the distances E_k and the length residuals.

        The objective F depends on the deviations only through E_k = |p_k - mean(p)|, so the
        directions this Jacobian cannot see are those F cannot see, whatever the residuals' size
        (rigid motions of the base among them).
        """
        r = self.residuals(z)
        jac = self.jacobian(z)
        n = len(self.data)
        dev = r[: 3 * n].reshape(n, 3)
        ddev = jac[: 3 * n].reshape(n, 3, -1)
        dist = np.linalg.norm(dev, axis=1)
        djac = np.einsum("ki,kij->kj", dev, ddev) / np.where(dist > 0, dist, 1.0)[:, None]
        return np.concatenate([djac, jac[3 * n :]])

    def length_errors(self, x: np.ndarray) -> dict[str, float]:
        """Measured minus reference length (mm) of each length reference, for parameters x."""
        r = self.residuals_batch(np.atleast_2d(x))[0]
        tail = r[len(r) - len(self.seat_pairs) :] / self.length_weights if self.seat_pairs else []
        return {ref.label(): float(v) for ref, v in zip(self.lengths, tail, strict=True)}
