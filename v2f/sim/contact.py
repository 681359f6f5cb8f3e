"""Per-fruit calibration of MuJoCo's soft contact, so that penetration under a pad force is the fruit's indentation.

MuJoCo's contact is an acceleration-level regularisation: for a static contact with impedance d(r) (solimp) and a
direct stiffness k (solref = (-k, -b)) the normal force is F(r) = k d(r)^2 r / (dmax^2 (1 - d(r)) A), where A is the
constraint's diagonal approximation, the sum of the two bodies' translational inverse weights (body_invweight0).
A linear d(r) over [0, width] gives a force between r^1 and r^3; fitting (k, dmin, dmax) to the fruit's own loading
curve makes the penetration a physical indentation over the operating force range. This module has the pure
functions; the scene applies them to the pad-fruit contact pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from v2f.physics.fruit import FruitBody

_IMPEDANCE_BOUNDS = (1e-4, 0.9999)  # MuJoCo clamps d to this interval


@dataclass(frozen=True)
class ContactCalibration:
    """Contact parameters of one pad-fruit pair, and the fit's quality over the force range it was fitted on."""

    stiffness: float  # k in solref = (-k, -b)
    damping: float  # b
    dmin: float
    dmax: float
    width_m: float
    force_range_n: tuple[float, float]
    max_indentation_error: float  # worst |r_mujoco / r_fruit - 1| over the range

    @property
    def solref(self) -> list[float]:
        return [-self.stiffness, -self.damping]

    @property
    def solimp(self) -> list[float]:
        return [self.dmin, self.dmax, self.width_m, 0.5, 1.0]


def impedance(penetration_m: ArrayLike, dmin: float, dmax: float, width_m: float) -> np.ndarray:
    """MuJoCo's solimp impedance d(r) with power 1: linear from dmin at r = 0 to dmax at r = width."""
    x = np.clip(np.asarray(penetration_m, float) / width_m, 0.0, 1.0)
    return np.clip(dmin + x * (dmax - dmin), *_IMPEDANCE_BOUNDS)


def static_contact_force_n(
    penetration_m: ArrayLike, stiffness: float, dmin: float, dmax: float, width_m: float, invweight: float
) -> np.ndarray:
    """Normal force that holds a static MuJoCo contact at penetration r (direct-stiffness solref)."""
    r = np.clip(np.asarray(penetration_m, float), 0.0, None)
    d = impedance(r, dmin, dmax, width_m)
    return stiffness * d**2 * r / (dmax**2 * (1.0 - d) * invweight)


def contact_frequency_rad_s(penetration_m: float, stiffness: float, dmin: float, dmax: float, width_m: float) -> float:
    """Natural frequency of the contact's reference dynamics at penetration r: sqrt(k) d(r) / dmax."""
    return float(np.sqrt(stiffness) * impedance(penetration_m, dmin, dmax, width_m) / dmax)


LAB_RATE_M_S = 20e-3 / 60.0  # the compression tests' 20 mm/min: the curve the V2F model learned from
BIOYIELD_RAMP_STEPS = 200  # one step over the whole ramp under-counts the relaxing Maxwell arm (2 % on an Ajwa)


def twin_bioyield_force_n(fruit: FruitBody) -> float:
    """The one definition of a twin fruit's bioyield force (N): the force at its bioyield deformation on the loading
    curve the pad contact is calibrated to (the lab's rate, in `BIOYIELD_RAMP_STEPS` steps). The oracle decides on
    it, the judge and the rollouts report it, and the contact's operating range ends below it."""
    ramp = np.linspace(0.0, float(fruit.bioyield_deformation_m[0]), BIOYIELD_RAMP_STEPS + 1)[1:]
    return float(fruit.ramp_force_n(ramp, LAB_RATE_M_S)[-1, 0])


CALIBRATION_DIGITS = 6  # what the MJCF export keeps; far below the fit's own error (see calibrate_contact)


def _significant(value: float, digits: int = CALIBRATION_DIGITS) -> float:
    """`value` correctly rounded to `digits` significant digits (Python's formatting, the same on every CPU)."""
    return float(f"{value:.{digits}g}")


# Where the shape of the law is searched: d(0) = dmin, d(width) = dmax and width = scale x the top indentation. The
# values are decimals (exact arithmetic on them is the same everywhere); each refinement searches +-1 step of the
# level above at a fifth of its step.
_DMIN_GRID = tuple(round(0.30 + 0.05 * i, 2) for i in range(14))  # 0.30 ... 0.95
_DMAX_GRID = tuple(round(0.60 + 0.03 * i, 2) for i in range(14))  # 0.60 ... 0.99
_LOG10_SCALE_GRID = tuple(round(0.1 * i, 1) for i in range(11))  # scale 1 ... 10
_REFINEMENTS = 2
_REFINE_POINTS = 11  # per axis: +-5 fifths of the level's step


def _best_stiffness(log_shape: np.ndarray, log_force: np.ndarray, log_k_max: np.ndarray):
    """Per candidate shape (rows), the log k that minimises the squared log-force error in closed form (the mean
    offset), capped at the stable maximum; and that error."""
    log_k = np.minimum(np.mean(log_force - log_shape, axis=1), log_k_max)
    sse = np.sum((log_k[:, None] + log_shape - log_force) ** 2, axis=1)
    return log_k, sse


def calibrate_contact(
    body: FruitBody,
    invweight: float,
    force_range_n: tuple[float, float],
    timestep_s: float,
    rate_m_s: float = LAB_RATE_M_S,
    damping_ratio: float = 1.0,
    max_frequency_steps: float = 0.5,
) -> ContactCalibration:
    """Fit (k, dmin, dmax, width) so MuJoCo's static force-penetration law follows the fruit's loading curve at
    `rate_m_s` (the lab's rate by default, so the twin's fruit is as stiff as the data said) over `force_range_n`.

    The fit keeps the contact's natural frequency below `max_frequency_steps / timestep_s` at the top of the range,
    so the stiffest fruit stays stable at the scene's time step.

    The twin must be the same on every CPU, so the fit has one answer: log k is linear in the log-force error and
    has a closed form for each shape (dmin, dmax, width), and the shape is the best point of a fixed grid, refined
    twice. An iterative solver lands on different points of the flat optimum under different BLAS kernels (0.8 % in
    k between two of them); here the candidates' errors differ by rounding only, so the same grid point wins. The
    parameters are then rounded to `CALIBRATION_DIGITS` significant digits, which absorbs the last-bit differences
    of the curve itself: 1e-6 relative in k moves the indentation by under 1e-6, against a fit error of ~10 %.
    """
    if body.n != 1:
        raise ValueError("calibrate one fruit at a time")
    lo, hi = force_range_n
    # Indentation per pad over the range, from the fruit's loading curve (monotonic below bioyield).
    r_grid = np.geomspace(1e-6, body.bioyield_deformation_m[0] / 2.0, 400)
    f_grid = body.ramp_force_n(2.0 * r_grid, rate_m_s)[:, 0]  # each pad indents by r
    keep = (f_grid >= lo) & (f_grid <= hi)
    if keep.sum() < 5:
        raise ValueError(f"force range {force_range_n} N is outside this fruit's loading curve below bioyield")
    r_fit, f_fit = r_grid[keep], f_grid[keep]
    r_top = float(r_fit[-1])
    log_force = np.log(f_fit)
    omega_max = max_frequency_steps / timestep_s

    def search(dmins, dmaxs, log_scales):
        dmin, dmax, log_scale = (a.ravel() for a in np.meshgrid(dmins, dmaxs, log_scales, indexing="ij"))
        ok = dmax >= dmin + 1e-3
        dmin, dmax, log_scale = dmin[ok], dmax[ok], log_scale[ok]
        width = 10.0**log_scale * r_top
        d = impedance(r_fit[None, :] / width[:, None], dmin[:, None], dmax[:, None], 1.0)
        log_shape = np.log(d**2 * r_fit[None, :] / (dmax[:, None] ** 2 * (1.0 - d) * invweight))
        # omega = sqrt(k) d(r_top) / dmax <= omega_max caps k.
        d_top = impedance(r_top / width, dmin, dmax, 1.0)
        log_k, sse = _best_stiffness(log_shape, log_force, 2.0 * np.log(omega_max * dmax / d_top))
        best = int(np.argmin(sse))
        return dmin[best], dmax[best], log_scale[best], log_k[best]

    steps = np.array([0.05, 0.03, 0.1])
    dmin, dmax, log_scale, log_k = search(np.array(_DMIN_GRID), np.array(_DMAX_GRID), np.array(_LOG10_SCALE_GRID))
    offsets = np.arange(_REFINE_POINTS) - _REFINE_POINTS // 2
    for _ in range(_REFINEMENTS):
        steps = steps / 5.0
        centre = (dmin, dmax, log_scale)
        axes = [np.round(c + steps[i] * offsets, 6) for i, c in enumerate(centre)]
        axes[0] = axes[0][(axes[0] >= _DMIN_GRID[0]) & (axes[0] <= _DMIN_GRID[-1])]
        axes[1] = axes[1][(axes[1] >= _DMAX_GRID[0]) & (axes[1] <= _DMAX_GRID[-1])]
        axes[2] = axes[2][(axes[2] >= _LOG10_SCALE_GRID[0]) & (axes[2] <= _LOG10_SCALE_GRID[-1])]
        dmin, dmax, log_scale, log_k = search(*axes)
    k = _significant(float(np.exp(log_k)))
    dmin, dmax = _significant(float(dmin)), _significant(float(dmax))
    width = _significant(float(10.0**log_scale * r_top))
    # Indentation error at each force: invert the fitted law on a fine grid.
    r_fine = np.geomspace(r_fit[0] / 4, width, 4000)
    f_fine = static_contact_force_n(r_fine, k, dmin, dmax, width, invweight)
    r_mujoco = np.interp(f_fit, f_fine, r_fine)
    error = _significant(float(np.max(np.abs(r_mujoco / r_fit - 1.0))))
    damping = _significant(2.0 * damping_ratio * np.sqrt(k))
    return ContactCalibration(k, damping, dmin, dmax, width, (float(lo), float(hi)), error)
