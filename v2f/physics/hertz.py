"""Hertz contact of elastic bodies against rigid plates.

Every function is vectorised over numpy arrays and uses SI units: lengths in m, forces in N, moduli and pressures
in Pa. The elliptical solution follows Johnson, *Contact Mechanics* (1985), section 4.2: for principal relative
curvatures A = 1/(2 R_x) <= B = 1/(2 R_y) the contact ellipse has semi-axes a (along x) >= b, eccentricity
e = sqrt(1 - b^2/a^2), and

    A = p0 b (K(e) - E(e)) / (E* a^2 e^2),   B = p0 b ((a/b)^2 E(e) - K(e)) / (E* a^2 e^2),
    delta = p0 b K(e) / E*,                  F = 2/3 pi a b p0,

with K and E the complete elliptic integrals of the first and second kind.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

from v2f import exact

FloatArray = NDArray[np.float64]


def effective_modulus_pa(
    youngs_modulus_pa: ArrayLike,
    poisson_ratio: ArrayLike,
    plate_modulus_pa: float = np.inf,
    plate_poisson_ratio: float = 0.0,
) -> FloatArray:
    """Contact modulus E* from 1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2; a rigid plate (E2 = inf) gives E/(1 - nu^2)."""
    body = (1.0 - np.asarray(poisson_ratio, float) ** 2) / np.asarray(youngs_modulus_pa, float)
    plate = 0.0 if np.isinf(plate_modulus_pa) else (1.0 - plate_poisson_ratio**2) / plate_modulus_pa
    return 1.0 / (body + plate)


# --- sphere on a rigid plate ---------------------------------------------------------------------------------------


def sphere_plate_force_n(indentation_m: ArrayLike, radius_m: ArrayLike, e_star_pa: ArrayLike) -> FloatArray:
    """Hertz force F = 4/3 E* sqrt(R) delta^(3/2) of a sphere pressed by `indentation_m` into a rigid plate."""
    delta = np.clip(np.asarray(indentation_m, float), 0.0, None)
    return 4.0 / 3.0 * np.asarray(e_star_pa, float) * np.sqrt(radius_m) * delta * np.sqrt(delta)  # no SIMD pow


def sphere_plate_indentation_m(force_n: ArrayLike, radius_m: ArrayLike, e_star_pa: ArrayLike) -> FloatArray:
    """Inverse of `sphere_plate_force_n`: delta = (3 F / (4 E* sqrt(R)))^(2/3)."""
    force = np.clip(np.asarray(force_n, float), 0.0, None)
    return (3.0 * force / (4.0 * np.asarray(e_star_pa, float) * np.sqrt(radius_m))) ** (2.0 / 3.0)


def sphere_contact_radius_m(force_n: ArrayLike, radius_m: ArrayLike, e_star_pa: ArrayLike) -> FloatArray:
    """Contact radius a = (3 F R / (4 E*))^(1/3)."""
    force = np.clip(np.asarray(force_n, float), 0.0, None)
    return np.cbrt(3.0 * force * np.asarray(radius_m, float) / (4.0 * np.asarray(e_star_pa, float)))


def peak_pressure_pa(
    force_n: ArrayLike, semi_axis_a_m: ArrayLike, semi_axis_b_m: ArrayLike | None = None
) -> FloatArray:
    """Hertz peak pressure p0 = 3 F / (2 pi a b); pass one semi-axis for a circular contact."""
    b = semi_axis_a_m if semi_axis_b_m is None else semi_axis_b_m
    return 3.0 * np.asarray(force_n, float) / (2.0 * np.pi * np.asarray(semi_axis_a_m, float) * np.asarray(b, float))


def mean_pressure_pa(
    force_n: ArrayLike, semi_axis_a_m: ArrayLike, semi_axis_b_m: ArrayLike | None = None
) -> FloatArray:
    """Mean contact pressure F / (pi a b) = 2/3 p0."""
    b = semi_axis_a_m if semi_axis_b_m is None else semi_axis_b_m
    return np.asarray(force_n, float) / (np.pi * np.asarray(semi_axis_a_m, float) * np.asarray(b, float))


def max_subsurface_shear_pa(peak_pressure: ArrayLike) -> FloatArray:
    """Maximum subsurface shear stress under a circular Hertz contact, 0.31 p0 at depth 0.48 a (nu = 0.3)."""
    return 0.31 * np.asarray(peak_pressure, float)


# --- ellipsoid on a rigid plate ------------------------------------------------------------------------------------


def _curvature_ratio(m: float) -> float:
    """B/A of the relative curvatures as a function of the squared eccentricity m = e^2 of the contact ellipse."""
    k, e = ellipk(m), ellipe(m)
    return float((e / (1.0 - m) - k) / (k - e))


_SMALLEST_M = 1e-8  # K - E ~ pi m / 4 keeps about 8 digits here


def contact_eccentricity(radius_x_m: float, radius_y_m: float) -> float:
    """Eccentricity of the Hertz contact ellipse of a body with principal radii R_x, R_y on a plate.

    The ratio of semi-axes depends on geometry alone, not on the force or the modulus.
    """
    ratio = max(radius_x_m, radius_y_m) / min(radius_x_m, radius_y_m)  # = B/A
    if ratio <= _curvature_ratio(_SMALLEST_M):
        return 0.0
    m = brentq(lambda m: _curvature_ratio(m) - ratio, _SMALLEST_M, 1.0 - 1e-14, xtol=1e-16, rtol=1e-14)
    return float(np.sqrt(m))


def unit_force_contact(radius_x_m: float, radius_y_m: float, e_star_pa: float) -> tuple[float, float, float]:
    """Semi-axes a >= b and indentation at F = 1 N; each scales as F^(1/3), F^(1/3), F^(2/3)."""
    e = contact_eccentricity(radius_x_m, radius_y_m)
    if e == 0.0:
        r = radius_x_m
        a = math.cbrt(3.0 * r / (4.0 * e_star_pa))
        return a, a, a * a / r
    m = e * e
    k, ee = ellipk(m), ellipe(m)
    curvature_a = 1.0 / (2.0 * max(radius_x_m, radius_y_m))
    a = math.cbrt(float(3.0 * (k - ee) / (2.0 * np.pi * e_star_pa * curvature_a * m)))
    b = a * np.sqrt(1.0 - m)
    p0 = 3.0 / (2.0 * np.pi * a * b)
    return a, float(b), float(p0 * b * k / e_star_pa)


def ellipsoid_plate_contact(
    force_n: ArrayLike, radius_x_m: float, radius_y_m: float, e_star_pa: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Semi-axes (a >= b) and indentation delta of an ellipsoidal body on a rigid plate under `force_n`."""
    a1, b1, d1 = unit_force_contact(radius_x_m, radius_y_m, e_star_pa)
    force = np.clip(np.asarray(force_n, float), 0.0, None)
    scale = exact.cbrt(force)
    return a1 * scale, b1 * scale, d1 * scale**2


def ellipsoid_plate_force_n(
    indentation_m: ArrayLike, radius_x_m: float, radius_y_m: float, e_star_pa: float
) -> FloatArray:
    """Force that presses an ellipsoidal body `indentation_m` into a rigid plate (inverse of the contact solution)."""
    _, _, d1 = unit_force_contact(radius_x_m, radius_y_m, e_star_pa)
    delta = np.clip(np.asarray(indentation_m, float), 0.0, None)
    ratio = delta / d1
    return ratio * np.sqrt(ratio)  # ratio^1.5 without numpy's SIMD pow, whose last bits vary by CPU


def ellipsoid_plate_indentation_m(
    force_n: ArrayLike, radius_x_m: float, radius_y_m: float, e_star_pa: float
) -> FloatArray:
    """Indentation of an ellipsoidal body on a rigid plate under `force_n`."""
    return ellipsoid_plate_contact(force_n, radius_x_m, radius_y_m, e_star_pa)[2]


def two_plate_force_n(
    total_deformation_m: ArrayLike, radius_x_m: float, radius_y_m: float, e_star_pa: float
) -> FloatArray:
    """Force between two rigid parallel plates squeezing a convex body, symmetric about its mid-plane.

    Each contact takes half of the total deformation D; for a sphere of diameter d this is F = E* sqrt(d) D^(3/2) / 3.
    """
    return ellipsoid_plate_force_n(0.5 * np.asarray(total_deformation_m, float), radius_x_m, radius_y_m, e_star_pa)


def two_plate_deformation_m(force_n: ArrayLike, radius_x_m: float, radius_y_m: float, e_star_pa: float) -> FloatArray:
    """Total plate-to-plate deformation D = 2 delta of a symmetric convex body under `force_n`."""
    return 2.0 * ellipsoid_plate_indentation_m(force_n, radius_x_m, radius_y_m, e_star_pa)


# --- the paper's Stage-2 stress ------------------------------------------------------------------------------------


def paper_hertz_stress_pa(
    youngs_modulus_pa: ArrayLike,
    poisson_ratio: ArrayLike,
    width_m: ArrayLike,
    strain_at_yield: ArrayLike,
    projected_area_m2: ArrayLike,
) -> FloatArray:
    """The paper's Stage-2 stress sigma_H = 4/3 E* sqrt(R_eq) delta^(3/2) / A0, with R_eq = Y0 and delta = eps Y0.

    `strain_at_yield` is a fraction (the dataset's eps_y / 100). The expression is dimensionless in length, so it gives
    the same number in any consistent length unit.
    """
    width = np.asarray(width_m, float)
    delta = np.asarray(strain_at_yield, float) * width
    force = sphere_plate_force_n(delta, width, effective_modulus_pa(youngs_modulus_pa, poisson_ratio))
    return force / np.asarray(projected_area_m2, float)
