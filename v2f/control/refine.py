"""In-hand refinement of the bioyield force from the closing curve (`v2f-refine`).

Evidence is only what the real cell measures: the load cell's force F_i at each POS count p_i of the 2F-85 (one count
is ~0.37 mm of opening). The closing distance x_i = width(p_1) - width(p_i) is the sum of the pad layers' compression
(two in series, 2 F / k_pad) and the fruit's plate-to-plate Hertz deformation D(F) = D_1(F) E*^(-2/3), D_1 the
measured geometry's deformation at E* = 1 Pa. Least squares over the unknown contact offset x0 and g = E*^(-2/3)
gives the fruit's stiffness and its standard error.

What that measures is the model's stiffness error delta = log(E* / E*_hat), not F_y itself. Given what the camera
saw, log F_y = log F_y_hat + b delta + u: b is the model's fitted slope of its log residual on delta
(`SetPoint.F_y_E_star_slope`; Hertz at a fixed bioyield pressure says -2, a lab may differ), and u is the rest of the
spread (the bioyield pressure's and eps_y's), which no curve below yield shows.
The prior (the model's log-normal F_y, its spread from the lower end of its two-sided 90 % interval) is split
accordingly: b delta with delta ~ N(0, s_E^2), s_E the model's log E* error on its training rows
(`SetPoint.E_star_log_sd`), and u the remaining variance; the stiffness's part is capped at STIFFNESS_SHARE of the
prior's variance, so no fit can claim to know F_y. The measurement updates delta by inverse-variance weights; u stays.
A perfect measurement therefore narrows the spread only to u's, and an uninformative one leaves the prior as it was.
The posterior's bound is taken at the envelope's lower_bound_percentile.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from v2f.model.conformal import LOWER_BOUND_PERCENTILE
from v2f.physics.geometry import pinch_radii_m
from v2f.physics.hertz import effective_modulus_pa, two_plate_deformation_m
from v2f.robot.gripper_2f85 import width_of_pos

MIN_POINTS = 4  # touching samples before the fit is trusted
STIFFNESS_SHARE = 0.75  # at most this much of the prior's log variance is put down to the stiffness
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
    pos: np.ndarray, force_n: np.ndarray, width_m: float, length_m: float, pad_compliance_m_n: float
) -> StiffnessFit | None:
    """E* of the fruit from touching samples (POS counts, forces), the pads' layers compressing by
    `pad_compliance_m_n` x force each (0 for rigid pads); None without enough distinct points."""
    pos, force = np.asarray(pos, float), np.asarray(force_n, float)
    if pos.size < MIN_POINTS or np.ptp(force) <= 0:
        return None
    closing = width_of_pos(pos[0]) - np.array([width_of_pos(p) for p in pos])
    fruit = closing - 2.0 * force * pad_compliance_m_n
    r1, r1p = pinch_radii_m(width_m, length_m)
    unit = two_plate_deformation_m(np.clip(force, 0.0, None), float(r1), float(r1p), 1.0)
    # The line fruit = offset + g unit by its normal equations, in correctly rounded sums (no LAPACK: the same bits
    # on every CPU).
    n, su, suu = float(pos.size), math.fsum(unit), math.fsum(unit * unit)
    sf, suf = math.fsum(fruit), math.fsum(unit * fruit)
    det = n * suu - su * su
    if not det > 0:
        return None
    g, offset = (n * suf - su * sf) / det, (suu * sf - su * suf) / det
    if g <= 0:
        return None
    dof = max(pos.size - 2, 1)
    sigma2 = math.fsum((fruit - offset - g * unit) ** 2) / dof
    # E* = g^-1.5, so the standard error of log E* is 1.5 se(g) / g, with var(g) = sigma2 n / det.
    return StiffnessFit(g**-1.5, 1.5 * math.sqrt(sigma2 * n / det) / g, offset, int(pos.size))


def refine_bioyield(
    fit: StiffnessFit,
    e_hat_pa: float,
    nu_hat: float,
    f_y_hat_n: float,
    f_y_interval_low_n: float,
    e_star_log_sd: float,
    f_y_slope: float,
    lower_percentile: float = LOWER_BOUND_PERCENTILE,
) -> Refinement:
    """Posterior F_y given the in-hand stiffness: the prior log-normal (spread from the two-sided 90 % interval's lower
    end, `f_y_interval_low_n`), its stiffness part (`f_y_slope` x a log E* error of sd `e_star_log_sd`) updated by the
    fit; its bound at `lower_percentile`."""
    if not (np.isfinite(e_star_log_sd) and e_star_log_sd > 0 and np.isfinite(f_y_slope)):
        raise ValueError(
            f"refine_bioyield: needs a stiffness spread > 0 and a finite slope, not {e_star_log_sd}, {f_y_slope}"
        )
    z = -float(stats.norm.ppf(lower_percentile / 100.0))
    e_star_hat = float(effective_modulus_pa(e_hat_pa, nu_hat))
    measured = f_y_hat_n * (fit.e_star_pa / e_star_hat) ** f_y_slope  # F_y if all of its error were the stiffness's
    prior_var = max(math.log(f_y_hat_n / max(f_y_interval_low_n, 1e-9)) / Z_TWO_SIDED_90, 1e-6) ** 2
    stiffness_var = min(e_star_log_sd**2, STIFFNESS_SHARE * prior_var / max(f_y_slope**2, 1e-12))  # of delta
    rest_var = prior_var - f_y_slope**2 * stiffness_var
    measured_var = max(fit.rel_se, 1e-6) ** 2
    gain = stiffness_var / (stiffness_var + measured_var)
    delta_mean, delta_var = gain * math.log(fit.e_star_pa / e_star_hat), gain * measured_var
    mean = math.log(f_y_hat_n) + f_y_slope * delta_mean
    sd = np.sqrt(f_y_slope**2 * delta_var + rest_var)
    return Refinement(
        e_star_hat_pa=e_star_hat,
        e_star_pa=fit.e_star_pa,
        F_y_prior_N=f_y_hat_n,
        F_y_measured_N=float(measured),
        F_y_posterior_N=math.exp(mean),
        F_y_lower_N=math.exp(mean - z * sd),
        n_points=fit.n_points,
    )
