"""Least-squares refinement of the free parameters on the stacked cone residuals."""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult, least_squares

from armcal.calib.residuals import ResidualModel


def fit_least_squares(
    model: ResidualModel, z0: np.ndarray, *, max_nfev: int = 200
) -> OptimizeResult:
    """``scipy.optimize.least_squares`` (Levenberg-Marquardt) on the free parameters from z0.

    Unbounded on purpose: a held parameter's deviation is absorbed by its partners (``a5`` takes
    ``lz * theta0_5`` when theta0_5 is held), and a partner sitting on a profile bound (a = 0 is
    the lower bound of every ``a``) must be free to cross it, or the fit fails by far more than
    the noise. The Jacobian is the model's batched central difference; ``x_scale="jac"`` puts mm
    and degrees on an equal footing. Returns scipy's result (``x`` are the free values).
    """
    return least_squares(
        model.residuals,
        np.asarray(z0, dtype=float),
        jac=model.jacobian,
        method="lm",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=max_nfev,
    )
