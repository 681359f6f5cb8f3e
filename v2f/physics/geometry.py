"""Ellipsoidal date geometry. Y0 is the maximum transverse diameter (width), Z0 the stem-to-tip length, in m."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from v2f.physics.hertz import FloatArray


def projected_area_m2(width_m: ArrayLike, length_m: ArrayLike) -> FloatArray:
    """Projected area of the ellipse of axes Y0, Z0 on the zy-plane: pi/4 Y0 Z0."""
    return np.pi / 4.0 * np.asarray(width_m, float) * np.asarray(length_m, float)


def paper_volume(projected_area: ArrayLike, width: ArrayLike) -> FloatArray:
    """The paper's volume V0 = 2/3 A0 Y0 (the prolate spheroid's volume when A0 is its projected ellipse), in the
    cube of the length unit of the inputs (m2 and m give m3, cm2 and cm give cm3)."""
    return 2.0 / 3.0 * np.asarray(projected_area, float) * np.asarray(width, float)


def prolate_volume_m3(width_m: ArrayLike, length_m: ArrayLike) -> FloatArray:
    """Volume pi/6 Y0^2 Z0 of a prolate spheroid of width Y0 and length Z0."""
    return np.pi / 6.0 * np.asarray(width_m, float) ** 2 * np.asarray(length_m, float)


def pinch_radii_m(width_m: ArrayLike, length_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Principal radii of curvature where a date is pinched across its width, at the end of its transverse axis.

    R1 = Y0/2 around the round cross-section and R1' = Z0^2 / (2 Y0) along the length (prolate spheroid).
    """
    width = np.asarray(width_m, float)
    return width / 2.0, np.asarray(length_m, float) ** 2 / (2.0 * width)


def equivalent_radius_m(width_m: ArrayLike, length_m: ArrayLike) -> FloatArray:
    """Geometric-mean radius R_e = sqrt(R1 R1') of the pinch contact, for the sphere formulas."""
    r1, r1p = pinch_radii_m(width_m, length_m)
    return np.sqrt(r1 * r1p)
