"""Split-conformal bounds in log space from out-of-group residuals (crepes), scored group by group.

The calibration residuals are log(y) - log(y_hat) of predictions for groups the fit never saw (inner group folds),
so the bounds are sized for an unseen (cultivar, hydration) group, not for a new fruit of a seen one. Such residuals
are group-correlated: a residual is the group's offset b_j (the error in the group's level) plus a within-group part
e. With 7-8 training groups the raw residuals form a handful of clusters, and a quantile of them jumps from cluster
to cluster. The scores are therefore every sum b_j + e_k of one group's mean offset and one within-group residual
(the group-mean-plus-within score): the predictive distribution of a new fruit of a new group, if offsets and
within-group errors are independent. Two-sided: crepes' ConformalRegressor at 90 %. One-sided lower bound (what
the set-point uses): the 5th percentile of crepes' conformal predictive system. Only the residuals and their group
labels are stored; the scores and the crepes objects are rebuilt from them, so an artifact holds plain data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from crepes import ConformalPredictiveSystem, ConformalRegressor

TWO_SIDED_CONFIDENCE = 0.90
LOWER_BOUND_PERCENTILE = 5.0  # one-sided 95 %


def group_plus_within(residuals: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Every sum of a group's mean residual and a within-group residual (of any group)."""
    _, index = np.unique(groups, return_inverse=True)
    offsets = np.bincount(index, weights=residuals) / np.bincount(index)
    within = residuals - offsets[index]
    return np.sort((offsets[:, None] + within[None, :]).ravel())


@dataclass
class LogConformal:
    residuals: np.ndarray  # log(y) - log(y_hat) on held-out groups
    groups: np.ndarray  # their group labels

    @classmethod
    def fit(cls, residuals: np.ndarray, groups: np.ndarray) -> LogConformal:
        return cls(np.asarray(residuals, float), np.asarray(groups, str))

    def _scores(self) -> np.ndarray:
        return group_plus_within(self.residuals, self.groups)

    def interval(self, log_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Two-sided 90 % bounds (kPa) around exp(log_hat)."""
        regressor = ConformalRegressor().fit(residuals=self._scores())
        bounds = regressor.predict_int(np.asarray(log_hat, float), confidence=TWO_SIDED_CONFIDENCE)
        return np.exp(bounds[:, 0]), np.exp(bounds[:, 1])

    def lower_bound(self, log_hat: np.ndarray) -> np.ndarray:
        """One-sided 95 % lower bound (kPa)."""
        system = ConformalPredictiveSystem().fit(residuals=self._scores())
        low = system.predict_percentiles(np.asarray(log_hat, float), lower_percentiles=LOWER_BOUND_PERCENTILE)
        return np.exp(np.asarray(low, float).reshape(len(log_hat)))
