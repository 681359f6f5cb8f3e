"""Split-conformal bounds in log space from out-of-group residuals (crepes).

The calibration residuals are log(y) - log(y_hat) of predictions for groups the fit never saw (inner
leave-one-group-out), so the bounds are sized for an unseen (cultivar, hydration) group, not for a new fruit of a seen
one. Two-sided: crepes' ConformalRegressor at 90 %. One-sided lower bound (what the set-point uses): the 5th
percentile of crepes' conformal predictive system, covering at least 95 % from below. Only the residuals are stored;
the crepes objects are rebuilt from them, so an artifact holds plain numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from crepes import ConformalPredictiveSystem, ConformalRegressor

TWO_SIDED_CONFIDENCE = 0.90
LOWER_BOUND_PERCENTILE = 5.0  # one-sided 95 %


@dataclass
class LogConformal:
    residuals: np.ndarray  # log(y) - log(y_hat) on held-out groups

    @classmethod
    def fit(cls, residuals: np.ndarray) -> LogConformal:
        return cls(np.sort(np.asarray(residuals, float)))

    def _regressor(self) -> ConformalRegressor:
        return ConformalRegressor().fit(residuals=self.residuals)

    def _system(self) -> ConformalPredictiveSystem:
        return ConformalPredictiveSystem().fit(residuals=self.residuals)

    def interval(self, log_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Two-sided 90 % bounds (kPa) around exp(log_hat)."""
        bounds = self._regressor().predict_int(np.asarray(log_hat, float), confidence=TWO_SIDED_CONFIDENCE)
        return np.exp(bounds[:, 0]), np.exp(bounds[:, 1])

    def lower_bound(self, log_hat: np.ndarray) -> np.ndarray:
        """One-sided 95 % lower bound (kPa)."""
        low = self._system().predict_percentiles(np.asarray(log_hat, float), lower_percentiles=LOWER_BOUND_PERCENTILE)
        return np.exp(np.asarray(low, float).reshape(len(log_hat)))
