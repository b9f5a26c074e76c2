"""Least-squares refinement of the free parameters on the stacked cone residuals."""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult, least_squares

from calib.residuals import ResidualModel


def fit_least_squares(
    model: ResidualModel,
    z0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    max_nfev: int = 200,
) -> OptimizeResult:
    """``scipy.optimize.least_squares`` (trust-region reflective, within the bounds) from z0.

    The Jacobian is the model's batched central difference; ``x_scale="jac"`` puts mm and
    degrees on an equal footing. Returns scipy's result (``x`` are the free values).
    """
    z0 = np.clip(z0, lower, upper)
    return least_squares(
        model.residuals,
        z0,
        jac=model.jacobian,
        bounds=(lower, upper),
        method="trf",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=max_nfev,
    )
