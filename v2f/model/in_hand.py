"""The yield stress's lower bound once the fruit's stiffness has been measured in hand (`v2f-probe`).

Calibrated as the camera's bounds are, on leave-one-group-out predictions (eps_y from the group's prior, as the
controller predicts): on those rows, delta = log E*_true - log E*_hat is Stage 1's stiffness error for a group the
fit never saw and r = log sigma_y - log sigma_hat the stress residual. Their least-squares line r = slope delta + u
splits the residual into what a stiffness measurement explains and the rest u (the bioyield pressure's and eps_y's),
whose out-of-group distribution `LogConformal` turns into a lower bound. A measurement delta_m of standard error
se is weighed against the held-out spread s of delta (its root mean square): delta's posterior mean is
g delta_m with g = s^2 / (s^2 + se^2) and its variance g se^2, so the prediction moves by slope g delta_m and the
bound drops by |slope| z sqrt(g) se more (z at the bound's percentile). An exact fit moves it by slope delta; a
useless one (se >> s) not at all, and then the bound pays |slope| z s for the stiffness it did not learn. A delta
outside the held-out range lies beyond what was calibrated (beyond its 99 % interval): `covers` says so, and the
controller then trusts no bound (it sets the fruit aside).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from v2f.model.conformal import LogConformal

Z_TWO_SIDED_99 = 2.5758293035489004  # the normal quantile at the upper end of a two-sided 99 % interval


@dataclass(frozen=True)
class InHandBound:
    slope: float  # d r / d delta on held-out rows
    conformal: LogConformal  # of u = r - slope delta, the same rows and groups
    delta_range: tuple[float, float]  # the held-out stiffness errors' extremes
    delta_sd: float  # their root mean square (about a zero mean)

    @classmethod
    def fit(cls, residuals: np.ndarray, stiffness_errors: np.ndarray, groups: np.ndarray) -> InHandBound:
        """From held-out stress residuals and stiffness errors (log, one per row) and their groups."""
        r, delta = np.asarray(residuals, float), np.asarray(stiffness_errors, float)
        # The line by its normal equations in correctly rounded sums: the same bits on every CPU.
        n, sd, sdd = float(r.size), math.fsum(delta), math.fsum(delta * delta)
        det = n * sdd - sd * sd
        slope = (n * math.fsum(delta * r) - sd * math.fsum(r)) / det if det > 0 else 0.0
        return cls(
            slope,
            LogConformal.fit(r - slope * delta, groups),
            (float(delta.min()), float(delta.max())),
            math.sqrt(math.fsum(delta * delta) / n),
        )

    def covers(self, delta: float, delta_se: float = 0.0) -> bool:
        """Whether a measured stiffness error may lie within what the bound was calibrated on: its two-sided 99 %
        interval (standard error `delta_se`) reaches the held-out range. A few noisy counts are no evidence of a
        fruit unlike the lab's."""
        reach = Z_TWO_SIDED_99 * delta_se
        return self.delta_range[0] <= delta + reach and delta - reach <= self.delta_range[1]

    def lower_bound_kpa(self, log_sigma_hat: float, delta: float, delta_se: float, percentile: float) -> float:
        """The yield stress's one-sided lower bound (kPa) at `percentile`, given a measured stiffness error `delta`
        with standard error `delta_se` (both log)."""
        z = -float(stats.norm.ppf(percentile / 100.0))
        gain = self.delta_sd**2 / (self.delta_sd**2 + delta_se**2)
        shift = self.slope * gain * delta - abs(self.slope) * z * math.sqrt(gain) * delta_se
        return float(self.conformal.lower_bound(np.array([log_sigma_hat + shift]), percentile)[0])
