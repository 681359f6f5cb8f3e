"""ASAE S368 modulus of elasticity from a force-deformation point of a convex body (Mohsenin; ASAE S368.4).

The standard writes E = 0.338 F (1 - nu^2) / D^(3/2) * [sum over contacts K (1/R + 1/R')^(1/3)]^(3/2), with the
coefficient K tabulated against cos(theta) = (1/R - 1/R') / (1/R + 1/R'). Here K is computed from the Hertz ellipse
itself, so the ASAE forms and `v2f.physics.hertz` agree exactly; the standard's table is reproduced to its printed
precision (see tests).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from v2f.physics.hertz import FloatArray, ellipsoid_plate_indentation_m

_ASAE_CONSTANT = 0.338


def cos_theta(radius_m: float, radius_prime_m: float) -> float:
    """cos(theta) = |1/R - 1/R'| / (1/R + 1/R') for principal radii R, R' of one contact."""
    inv, inv_p = 1.0 / radius_m, 1.0 / radius_prime_m
    return abs(inv - inv_p) / (inv + inv_p)


def asae_k(radius_m: float, radius_prime_m: float) -> float:
    """ASAE coefficient K of one contact: D = 0.338^(2/3) K (F/E*)^(2/3) (1/R + 1/R')^(1/3) for delta of a Hertz contact."""
    delta_unit = float(ellipsoid_plate_indentation_m(1.0, radius_m, radius_prime_m, 1.0))
    return delta_unit / (_ASAE_CONSTANT ** (2.0 / 3.0) * (1.0 / radius_m + 1.0 / radius_prime_m) ** (1.0 / 3.0))


def asae_k_from_cos_theta(cos_th: float) -> float:
    """K for a given cos(theta); K depends on the ratio of curvatures only."""
    if not 0.0 <= cos_th < 1.0:
        raise ValueError(f"cos(theta) must lie in [0, 1), got {cos_th}")
    return asae_k(1.0, (1.0 + cos_th) / (1.0 - cos_th))


def _contact_term(radius_m: float, radius_prime_m: float) -> float:
    return asae_k(radius_m, radius_prime_m) * (1.0 / radius_m + 1.0 / radius_prime_m) ** (1.0 / 3.0)


def asae_modulus_one_plate_pa(
    force_n: ArrayLike, deformation_m: ArrayLike, poisson_ratio: ArrayLike, radius_m: float, radius_prime_m: float
) -> FloatArray:
    """E of a convex body on one rigid plate (the other side supported flat), from the plate's deformation D."""
    term = _contact_term(radius_m, radius_prime_m)
    return _modulus(force_n, deformation_m, poisson_ratio, term)


def asae_modulus_two_plate_pa(
    force_n: ArrayLike,
    deformation_m: ArrayLike,
    poisson_ratio: ArrayLike,
    radius_upper_m: float,
    radius_prime_upper_m: float,
    radius_lower_m: float | None = None,
    radius_prime_lower_m: float | None = None,
) -> FloatArray:
    """E of a convex body squeezed between two parallel plates, from the total deformation D; lower radii default to the upper."""
    lower = (
        (radius_upper_m, radius_prime_upper_m)
        if radius_lower_m is None
        else (radius_lower_m, radius_prime_lower_m if radius_prime_lower_m is not None else radius_lower_m)
    )
    term = _contact_term(radius_upper_m, radius_prime_upper_m) + _contact_term(*lower)
    return _modulus(force_n, deformation_m, poisson_ratio, term)


def _modulus(force_n: ArrayLike, deformation_m: ArrayLike, poisson_ratio: ArrayLike, term: float) -> FloatArray:
    force = np.asarray(force_n, float)
    deformation = np.asarray(deformation_m, float)
    nu = np.asarray(poisson_ratio, float)
    return _ASAE_CONSTANT * force * (1.0 - nu**2) / deformation**1.5 * term**1.5
