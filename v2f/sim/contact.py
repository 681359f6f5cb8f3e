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
from scipy.optimize import least_squares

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

    def law(params: np.ndarray, r: np.ndarray) -> np.ndarray:
        log_k, dmin, dmax, width_scale = params
        return static_contact_force_n(r, float(np.exp(log_k)), dmin, dmax, width_scale * r_top, invweight)

    def residual(params: np.ndarray) -> np.ndarray:
        log_k, dmin, dmax, width_scale = params
        omega = contact_frequency_rad_s(r_top, float(np.exp(log_k)), dmin, dmax, width_scale * r_top)
        stability = 10.0 * max(0.0, omega * timestep_s / max_frequency_steps - 1.0)
        return np.append(np.log(law(params, r_fit) / f_fit), stability)

    # The log-force error is ~3/2 of the indentation error for a Hertz-like law.
    k0 = f_fit[-1] * 0.25 * 0.5 * invweight / (0.25 * r_top)
    fit = least_squares(
        residual, x0=[np.log(k0), 0.6, 0.9, 1.25], bounds=([-20.0, 0.3, 0.6, 0.3], [30.0, 0.95, 0.99, 10.0])
    )
    log_k, dmin, dmax, width_scale = fit.x
    dmax = max(dmax, dmin + 1e-3)
    k, width = float(np.exp(log_k)), float(width_scale * r_top)
    # Indentation error at each force: invert the fitted law on a fine grid.
    r_fine = np.geomspace(r_fit[0] / 4, width, 4000)
    f_fine = static_contact_force_n(r_fine, k, dmin, dmax, width, invweight)
    r_mujoco = np.interp(f_fit, f_fine, r_fine)
    error = float(np.max(np.abs(r_mujoco / r_fit - 1.0)))
    damping = float(2.0 * damping_ratio * np.sqrt(k))
    return ContactCalibration(k, damping, float(dmin), float(dmax), width, (float(lo), float(hi)), error)
