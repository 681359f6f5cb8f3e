"""In-hand refinement of the bioyield force from the closing curve (`v2f-refine`).

Evidence is only what the real cell measures: the load cell's force F_i at each POS count p_i of the 2F-85 (one count
is ~0.37 mm of opening). The closing distance x_i = width(p_1) - width(p_i) is the sum of the pad layers' compression
(two in series, 2 F / k_pad) and the fruit's plate-to-plate Hertz deformation D(F) = D_1(F) E*^(-2/3), D_1 the
measured geometry's deformation at E* = 1 Pa. Least squares over the unknown contact offset x0 and g = E*^(-2/3)
gives the fruit's stiffness; with the bioyield pressure the vision implies held fixed, F_y scales as E*^-2, so
F_y = F_y_hat (E*_hat / E*)^2. The prior (the model's log-normal F_y, its spread from the lower end of the model's
two-sided 90 % interval, a 5th percentile whatever the envelope's) and this measurement combine in log space, each
weighted by its variance; the posterior's bound is taken at the envelope's lower_bound_percentile.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from v2f.model.conformal import LOWER_BOUND_PERCENTILE
from v2f.physics.geometry import pinch_radii_m
from v2f.physics.hertz import effective_modulus_pa, two_plate_deformation_m
from v2f.robot.gripper_2f85 import width_of_pos

MIN_POINTS = 4  # touching samples before the fit is trusted
Z_TWO_SIDED_90 = 1.6448536269514722  # the normal quantile at the lower end of a two-sided 90 % interval


@dataclass(frozen=True)
class StiffnessFit:
    e_star_pa: float
    rel_se: float  # standard error of log E*
    offset_m: float  # closing distance at zero force
    n_points: int


@dataclass(frozen=True)
class Refinement:
    e_star_hat_pa: float  # the model's
    e_star_pa: float  # measured in hand
    F_y_prior_N: float
    F_y_measured_N: float
    F_y_posterior_N: float
    F_y_lower_N: float  # one-sided bound of the posterior, at the prior's percentile
    n_points: int

    def to_json(self) -> dict:
        return asdict(self)


def fit_stiffness(
    pos: np.ndarray, force_n: np.ndarray, width_m: float, length_m: float, pad_stiffness_n_m: float
) -> StiffnessFit | None:
    """E* of the fruit from touching samples (POS counts, forces); None without enough distinct points."""
    pos, force = np.asarray(pos, float), np.asarray(force_n, float)
    if pos.size < MIN_POINTS or np.ptp(force) <= 0:
        return None
    closing = width_of_pos(pos[0]) - np.array([width_of_pos(p) for p in pos])
    fruit = closing - 2.0 * force / pad_stiffness_n_m
    r1, r1p = pinch_radii_m(width_m, length_m)
    unit = two_plate_deformation_m(np.clip(force, 0.0, None), float(r1), float(r1p), 1.0)
    design = np.column_stack([np.ones_like(unit), unit])
    coef, *_ = np.linalg.lstsq(design, fruit, rcond=None)
    offset, g = coef
    if g <= 0:
        return None
    dof = max(pos.size - 2, 1)
    sigma2 = float(np.sum((fruit - design @ coef) ** 2)) / dof
    cov = sigma2 * np.linalg.pinv(design.T @ design)
    # E* = g^-1.5, so the standard error of log E* is 1.5 se(g) / g.
    return StiffnessFit(float(g**-1.5), float(1.5 * np.sqrt(cov[1, 1]) / g), float(offset), int(pos.size))


def refine_bioyield(
    fit: StiffnessFit,
    e_hat_pa: float,
    nu_hat: float,
    f_y_hat_n: float,
    f_y_interval_low_n: float,
    lower_percentile: float = LOWER_BOUND_PERCENTILE,
) -> Refinement:
    """Posterior F_y: the prior log-normal (spread from the two-sided 90 % interval's lower end,
    `f_y_interval_low_n`) times the in-hand measurement; its bound at `lower_percentile`."""
    z = -float(stats.norm.ppf(lower_percentile / 100.0))
    e_star_hat = float(effective_modulus_pa(e_hat_pa, nu_hat))
    measured = f_y_hat_n * (e_star_hat / fit.e_star_pa) ** 2
    prior_sd = max(np.log(f_y_hat_n / max(f_y_interval_low_n, 1e-9)) / Z_TWO_SIDED_90, 1e-6)
    measured_sd = max(2.0 * fit.rel_se, 1e-6)
    w_prior, w_meas = prior_sd**-2, measured_sd**-2
    mean = (w_prior * np.log(f_y_hat_n) + w_meas * np.log(measured)) / (w_prior + w_meas)
    sd = (w_prior + w_meas) ** -0.5
    return Refinement(
        e_star_hat_pa=e_star_hat,
        e_star_pa=fit.e_star_pa,
        F_y_prior_N=f_y_hat_n,
        F_y_measured_N=float(measured),
        F_y_posterior_N=float(np.exp(mean)),
        F_y_lower_N=float(np.exp(mean - z * sd)),
        n_points=fit.n_points,
    )
