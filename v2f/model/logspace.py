"""Log-space design of the proposed model: Hertz is a product of powers, so its logarithm is linear.

Numeric inputs enter as logarithms; cultivar and hydration as full one-hot codings (no dropped reference), so that a
ridge penalty shrinks every level towards the mean and an interaction never seen in training contributes zero.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from v2f.lab.priors import CULTIVARS, HYDRATION_STATES
from v2f.model.features import feature_matrix

# V0 = 2/3 A0 Y0 in the paper's schema: its logarithm adds no information to these.
LOG_INPUTS = ("Y0_cm", "Z0_cm", "A0_cm2", "eps_y")
INTERACTIONS = tuple((c, h) for c in CULTIVARS for h in HYDRATION_STATES)


def log_inputs(frame: pd.DataFrame, source: str = "data") -> np.ndarray:
    """log of Y0 (cm), Z0 (cm), A0 (cm^2), eps_y (percent) per row; bad inputs raise InputError naming the feature."""
    x = feature_matrix(frame, source)
    return np.log(x[:, [0, 1, 2, 8]])


def level_codes(frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """One-hot main effects (cultivar then hydration, 6 columns) and cultivar x hydration interactions (9 columns)."""
    dt, hs = frame["date_type"].astype(str).to_numpy(), frame["hydration_state"].astype(str).to_numpy()
    main = np.column_stack([dt == c for c in CULTIVARS] + [hs == h for h in HYDRATION_STATES]).astype(float)
    inter = np.column_stack([(dt == c) & (hs == h) for c, h in INTERACTIONS]).astype(float)
    return main, inter


def ridge(
    x: np.ndarray, y: np.ndarray, penalty: np.ndarray, prior: np.ndarray | None = None
) -> tuple[float, np.ndarray]:
    """Least squares with an unpenalised intercept and per-column penalties towards `prior` (default 0).

    Minimises |y - b - x w|^2 + sum_j penalty_j (w_j - prior_j)^2; returns (b, w).
    """
    prior = np.zeros(x.shape[1]) if prior is None else prior
    x_mean, y_mean = x.mean(axis=0), float(y.mean())
    xc = x - x_mean
    w = np.linalg.solve(xc.T @ xc + np.diag(penalty), xc.T @ (y - y_mean) + penalty * prior)
    return y_mean - float(x_mean @ w), w
