"""The pad-date contact calibration has one answer: last-bit changes of the fruit's curve (what another BLAS kernel or
SIMD path gives) leave it unchanged, its stiffness is the closed-form optimum for its shape, and it keeps the
contact stable at the scene's time step."""

from __future__ import annotations

import numpy as np
import pytest

from v2f.lab.sampling import draw_fruit, material_of, sample_rng
from v2f.physics.fruit import FruitBody
from v2f.sim.contact import (
    CALIBRATION_DIGITS,
    LAB_RATE_M_S,
    calibrate_contact,
    contact_frequency_rad_s,
    static_contact_force_n,
    twin_bioyield_force_n,
)

INVWEIGHT = 60.0  # about the scene's pad + date inverse weight
TIMESTEP_S = 0.0005
FRUITS = [("Ajwa", "Normal", 0), ("Barhi", "Moistened", 3), ("Sagai", "Dried", 5)]


def _fruit(cultivar, hydration, seed):
    sample = draw_fruit(sample_rng(seed, 0), cultivar, hydration)
    body = FruitBody(sample.width_m, sample.length_m, material_of([sample]))
    bioyield = twin_bioyield_force_n(body)
    return body, (min(0.05, 0.2 * bioyield), 0.9 * bioyield)


@pytest.mark.parametrize("fruit", FRUITS)
def test_last_bit_changes_of_the_curve_leave_the_calibration_unchanged(fruit, monkeypatch):
    body, force_range = _fruit(*fruit)
    reference = calibrate_contact(body, INVWEIGHT, force_range, TIMESTEP_S)
    original = FruitBody.ramp_force_n
    rng = np.random.default_rng(0)

    def jittered(self, deformation_m, rate_m_s):
        forces = original(self, deformation_m, rate_m_s)
        return forces * (1.0 + 4e-16 * rng.choice([-1.0, 1.0], forces.shape))  # about 2 ulp

    monkeypatch.setattr(FruitBody, "ramp_force_n", jittered)
    for _ in range(3):
        assert calibrate_contact(body, INVWEIGHT, force_range, TIMESTEP_S) == reference


@pytest.mark.parametrize("fruit", FRUITS)
def test_the_stiffness_is_the_optimum_for_its_shape_and_the_contact_is_stable(fruit):
    body, force_range = _fruit(*fruit)
    cal = calibrate_contact(body, INVWEIGHT, force_range, TIMESTEP_S)
    for value in (cal.stiffness, cal.damping, cal.dmin, cal.dmax, cal.width_m):
        assert float(f"{value:.{CALIBRATION_DIGITS}g}") == value  # on the six-digit grid the MJCF keeps
    r = np.geomspace(1e-6, body.bioyield_deformation_m[0] / 2.0, 400)
    f = body.ramp_force_n(2.0 * r, LAB_RATE_M_S)[:, 0]
    keep = (f >= force_range[0]) & (f <= force_range[1])
    r, f = r[keep], f[keep]

    def sse(k):
        return float(np.sum(np.log(static_contact_force_n(r, k, cal.dmin, cal.dmax, cal.width_m, INVWEIGHT) / f) ** 2))

    omega_step = contact_frequency_rad_s(r[-1], cal.stiffness, cal.dmin, cal.dmax, cal.width_m) * TIMESTEP_S
    assert omega_step <= 0.5 * (1 + 1e-5)
    # Finite differences in log k: a minimum unless the stability cap holds k below it (then softer is worse).
    h = 1e-3
    softer, stiffer = sse(cal.stiffness * np.exp(-h)), sse(cal.stiffness * np.exp(h))
    assert softer >= sse(cal.stiffness) * (1 - 1e-9)
    if omega_step < 0.5 * (1 - 1e-3):
        assert stiffer >= sse(cal.stiffness) * (1 - 1e-9)
    assert 0.3 <= cal.dmin < cal.dmax <= 0.99 and cal.max_indentation_error < 0.3
