"""Coulomb friction limits of a two-finger parallel grasp."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from v2f.physics.hertz import FloatArray

STANDARD_GRAVITY_M_S2 = 9.80665


def coulomb_min_grip_force_n(
    mass_kg: ArrayLike, friction_coefficient: ArrayLike, max_acceleration_m_s2: ArrayLike = 0.0, n_contacts: int = 2
) -> FloatArray:
    """Smallest normal force per pad holding the fruit in transport: m (g + a_max) / (n mu_s), n = 2 for two fingers."""
    load = np.asarray(mass_kg, float) * (STANDARD_GRAVITY_M_S2 + np.asarray(max_acceleration_m_s2, float))
    return load / (n_contacts * np.asarray(friction_coefficient, float))


def slip_margin(
    normal_force_n: ArrayLike,
    mass_kg: ArrayLike,
    friction_coefficient: ArrayLike,
    max_acceleration_m_s2: ArrayLike = 0.0,
    n_contacts: int = 2,
) -> FloatArray:
    """Ratio of the friction capacity n mu_s F_n to the load m (g + a_max); above 1 the grasp holds."""
    minimum = coulomb_min_grip_force_n(mass_kg, friction_coefficient, max_acceleration_m_s2, n_contacts)
    return np.asarray(normal_force_n, float) / minimum


def max_acceleration_at_margin_m_s2(
    normal_force_n: ArrayLike,
    mass_kg: ArrayLike,
    friction_coefficient: ArrayLike,
    margin: ArrayLike,
    n_contacts: int = 2,
) -> FloatArray:
    """The acceleration a at which a grip of `normal_force_n` per pad keeps `margin` over the Coulomb minimum, the
    inverse of `coulomb_min_grip_force_n`: F_n = margin m (g + a) / (n mu_s), so a = n mu_s F_n / (margin m) - g
    (below -g: no acceleration at all keeps the margin)."""
    capacity = n_contacts * np.asarray(friction_coefficient, float) * np.asarray(normal_force_n, float)
    return capacity / (np.asarray(margin, float) * np.asarray(mass_kg, float)) - STANDARD_GRAVITY_M_S2
