"""The yield stress's lower bound once the fruit's stiffness has been measured in hand (`v2f-probe`).

Calibrated as the camera's bounds are, on leave-one-group-out predictions (eps_y from the group's prior, as the
controller predicts): on those rows, delta = log E*_true - log E*_hat is Stage 1's stiffness error for a group the
fit never saw and r = log sigma_y - log sigma_hat the stress residual. Their least-squares line r = slope delta + u
splits the residual into what a stiffness measurement explains and the rest u (the bioyield pressure's and eps_y's),
whose out-of-group distribution `LogConformal` turns into a lower bound. A measured delta moves the prediction by
slope x delta; its standard error is taken against the fruit (the delta at the end of its one-sided interval that
lowers the bound), so a poor fit cannot raise the bound. A delta outside the held-out range lies beyond what was
calibrated: `covers` says so, and the controller then trusts no bound (it sets the fruit aside).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from v2f.model.conformal import LogConformal


@dataclass(frozen=True)
class InHandBound:
    slope: float  # d r / d delta on held-out rows
    conformal: LogConformal  # of u = r - slope delta, the same rows and groups
    delta_range: tuple[float, float]  # the held-out stiffness errors' extremes

    @classmethod
    def fit(cls, residuals: np.ndarray, stiffness_errors: np.ndarray, groups: np.ndarray) -> InHandBound:
        """From held-out stress residuals and stiffness errors (log, one per row) and their groups."""
        r, delta = np.asarray(residuals, float), np.asarray(stiffness_errors, float)
        # The line by its normal equations in correctly rounded sums: the same bits on every CPU.
        n, sd, sdd = float(r.size), math.fsum(delta), math.fsum(delta * delta)
        det = n * sdd - sd * sd
        slope = (n * math.fsum(delta * r) - sd * math.fsum(r)) / det if det > 0 else 0.0
        return cls(slope, LogConformal.fit(r - slope * delta, groups), (float(delta.min()), float(delta.max())))

    def covers(self, delta: float) -> bool:
        """Whether a measured stiffness error lies within what the bound was calibrated on."""
        return self.delta_range[0] <= delta <= self.delta_range[1]

    def lower_bound_kpa(self, log_sigma_hat: float, delta: float, delta_se: float, percentile: float) -> float:
        """The yield stress's one-sided lower bound (kPa) at `percentile`, given a measured stiffness error `delta`
        with standard error `delta_se` (both log)."""
        z = -float(stats.norm.ppf(percentile / 100.0))
        shift = self.slope * delta - abs(self.slope) * z * delta_se
        return float(self.conformal.lower_bound(np.array([log_sigma_hat + shift]), percentile)[0])
