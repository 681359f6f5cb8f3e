"""Log-space design of the proposed model: Hertz is a product of powers, so its logarithm is linear.

Numeric inputs enter as logarithms; cultivar and hydration as full one-hot codings (no dropped reference), so that a
ridge penalty shrinks every level towards the mean and an interaction never seen in training contributes zero.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from v2f import exact
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES
from v2f.model.features import feature_matrix

# V0 = 2/3 A0 Y0 in the paper's schema: its logarithm adds no information to these.
LOG_INPUTS = ("Y0_cm", "Z0_cm", "A0_cm2", "eps_y")
INTERACTIONS = tuple((c, h) for c in CULTIVARS for h in HYDRATION_STATES)


def log_inputs(frame: pd.DataFrame, source: str = "data") -> np.ndarray:
    """log of Y0 (cm), Z0 (cm), A0 (cm^2), eps_y (percent) per row; bad inputs raise InputError naming the feature."""
    x = feature_matrix(frame, source)
    return exact.log(x[:, [0, 1, 2, 8]])


def level_codes(frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """One-hot main effects (cultivar then hydration, 6 columns) and cultivar x hydration interactions (9 columns)."""
    dt, hs = frame["date_type"].astype(str).to_numpy(), frame["hydration_state"].astype(str).to_numpy()
    main = np.column_stack([dt == c for c in CULTIVARS] + [hs == h for h in HYDRATION_STATES]).astype(float)
    inter = np.column_stack([(dt == c) & (hs == h) for c, h in INTERACTIONS]).astype(float)
    return main, inter


def ridge(
    x: np.ndarray,
    y: np.ndarray,
    penalty: np.ndarray,
    prior: np.ndarray | None = None,
    weights: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """Weighted least squares with an unpenalised intercept and per-column penalties towards `prior` (default 0).

    Minimises sum_i weights_i (y_i - b - x_i w)^2 + sum_j penalty_j (w_j - prior_j)^2; returns (b, w).
    """
    prior = np.zeros(x.shape[1]) if prior is None else prior
    weights = np.ones(len(y)) if weights is None else weights
    # In fixed-order sums and an elementwise solve (`v2f.exact`): the same fit under every BLAS kernel.
    share = weights / math.fsum(weights)
    x_mean, y_mean = (x * share[:, None]).sum(axis=0), math.fsum(share * y)
    xc = x - x_mean
    xw = xc * weights[:, None]
    gram = exact.weighted_gram(xw, xc) + np.diag(penalty)
    w = exact.solve(gram, (xw * (y - y_mean)[:, None]).sum(axis=0) + penalty * prior)
    return y_mean - math.fsum(x_mean * w), w


HUBER_K = 2.0  # robust standard deviations: about 99 % efficiency under Gaussian noise, a 4-sigma outlier halved


def huber_ridge(
    x: np.ndarray, y: np.ndarray, penalty: np.ndarray, prior: np.ndarray | None = None, iterations: int = 20
) -> tuple[float, np.ndarray]:
    """`ridge` under Huber's loss by iteratively reweighted least squares: a gross outlier (a cracked fruit, a
    mislabelled row) pulls the fit with a bounded weight instead of its square. The scale is the residuals' MAD."""
    weights = np.ones(len(y))
    for _ in range(iterations):
        b, w = ridge(x, y, penalty, prior, weights)
        residual = y - b - exact.row_dot(x, w)
        scale = 1.4826 * float(np.median(np.abs(residual - np.median(residual)))) + 1e-12
        weights = np.minimum(1.0, HUBER_K * scale / np.maximum(np.abs(residual), 1e-12))
    return b, w
