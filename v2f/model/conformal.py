"""Split-conformal bounds in log space from out-of-group residuals (crepes), scored group by group.

The calibration residuals are log(y) - log(y_hat) of predictions for groups the fit never saw (leave-one-group-out),
so the bounds are sized for an unseen (cultivar, hydration) group, not for a new fruit of a seen one. Such residuals
are group-correlated: a residual is the group's offset b_j (the error in the group's level) plus a within-group part
e. With 7-8 training groups the raw residuals form a handful of clusters, and a quantile of them jumps from cluster
to cluster. The scores are therefore every sum b_j + e_k of one group's mean offset and one within-group residual
(the group-mean-plus-within score): the predictive distribution of a new fruit of a new group, if offsets and
within-group errors are independent. Two-sided: crepes' ConformalRegressor at 90 %.

One-sided lower bound (what the set-point uses): with K = 7-8 calibration groups the 5 % tail of a new group's offset
lies beyond the data (no rank of K group scores is a 95 % bound for K < 19), so the offsets enter through their
Student-t predictive distribution, mean + sd sqrt(1 + 1/K) t_{K-1}, the textbook prediction interval for one more
draw from a normal sample of K; crepes' conformal predictive system runs on every sum of one of its quantiles and one
within-group residual (the within part stays distribution-free), and its 5th percentile is the bound. Only the
residuals and their group labels are stored; the scores and the crepes objects are rebuilt from them, so an artifact
holds plain data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from crepes import ConformalPredictiveSystem, ConformalRegressor
from scipy import stats

from v2f import exact
from v2f.errors import InputError

TWO_SIDED_CONFIDENCE = 0.90
LOWER_BOUND_PERCENTILE = 5.0  # one-sided 95 %: the default of the set-point's bound
OFFSET_QUANTILES = 200  # points of a new group's offset distribution


def _split(residuals: np.ndarray, groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(each group's mean residual, every residual less its group's mean)."""
    _, index = np.unique(groups, return_inverse=True)
    offsets = np.bincount(index, weights=residuals) / np.bincount(index)
    return offsets, residuals - offsets[index]


def group_plus_within(residuals: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Every sum of a group's mean residual and a within-group residual (of any group)."""
    offsets, within = _split(residuals, groups)
    return np.sort((offsets[:, None] + within[None, :]).ravel())


def new_group_plus_within(residuals: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Every sum of a quantile of a new group's offset (Student t, K - 1 degrees of freedom, from the K groups' mean
    residuals) and a within-group residual."""
    offsets, within = _split(residuals, groups)
    k = len(offsets)
    levels = (np.arange(OFFSET_QUANTILES) + 0.5) / OFFSET_QUANTILES
    new = offsets.mean() + offsets.std(ddof=1) * np.sqrt(1.0 + 1.0 / k) * stats.t.ppf(levels, k - 1)
    return np.sort((new[:, None] + within[None, :]).ravel())


@dataclass
class LogConformal:
    residuals: np.ndarray  # log(y) - log(y_hat) on held-out groups
    groups: np.ndarray  # their group labels

    @classmethod
    def fit(cls, residuals: np.ndarray, groups: np.ndarray) -> LogConformal:
        groups = np.asarray(groups, str)
        if len(set(groups)) < 2:
            raise InputError("training data: the intervals need held-out residuals of at least 2 groups")
        return cls(np.asarray(residuals, float), groups)

    def _scores(self) -> np.ndarray:
        return group_plus_within(self.residuals, self.groups)

    def interval(self, log_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Two-sided 90 % bounds (kPa) around exp(log_hat)."""
        regressor = ConformalRegressor().fit(residuals=self._scores())
        bounds = regressor.predict_int(np.asarray(log_hat, float), confidence=TWO_SIDED_CONFIDENCE)
        return exact.exp(bounds[:, 0]), exact.exp(bounds[:, 1])

    def lower_bound(self, log_hat: np.ndarray, percentile: float = LOWER_BOUND_PERCENTILE) -> np.ndarray:
        """One-sided lower bound (kPa) at `percentile` of the predictive distribution (5: the 95 % bound)."""
        system = ConformalPredictiveSystem().fit(residuals=new_group_plus_within(self.residuals, self.groups))
        low = system.predict_percentiles(np.asarray(log_hat, float), lower_percentiles=percentile)
        return exact.exp(np.asarray(low, float).reshape(len(log_hat)))
