"""The constitutive model: Hertz when simple, relaxation, bioyield, residual set."""

import numpy as np
import pytest

from v2f.physics.fruit import FruitBody, FruitMaterial
from v2f.physics.hertz import effective_modulus_pa, two_plate_force_n

ELASTIC = FruitMaterial(
    relaxed_modulus_pa=4e5,
    poisson_ratio=0.4,
    maxwell_modulus_ratio=0.0,
    relaxation_time_s=5.0,
    bioyield_pressure_pa=1e9,
    skin_stiffness_n_per_m=0.0,
    flesh_thickness_m=np.inf,
)


def test_purely_elastic_body_is_two_plate_hertz():
    body = FruitBody(0.026, 0.034, ELASTIC)
    d = np.linspace(0, 1e-3, 50)
    force = np.array([body.step(x, 0.01)[0] for x in d])
    expected = two_plate_force_n(d, 0.013, 0.034**2 / (2 * 0.026), effective_modulus_pa(4e5, 0.4))
    np.testing.assert_allclose(force, expected, rtol=1e-6, atol=1e-12)


def test_stress_relaxes_to_the_relaxed_modulus_at_constant_deformation():
    material = FruitMaterial(4e5, 0.4, 0.6, 2.0, 1e9, 0.0, np.inf)
    body = FruitBody(0.026, 0.034, material)
    for x in np.linspace(0, 8e-4, 41)[1:]:
        peak = body.step(x, 0.005)[0]
    for _ in range(4000):  # 20 s = 10 tau
        held = body.step(8e-4, 0.005)[0]
    relaxed = two_plate_force_n(8e-4, 0.013, 0.034**2 / 0.052, effective_modulus_pa(4e5, 0.4))
    assert peak > 1.3 * relaxed
    assert held == pytest.approx(relaxed, rel=1e-3)


def test_bioyield_is_a_local_maximum_at_the_critical_deformation():
    material = FruitMaterial(3e5, 0.4, 0.0, 5.0, 4e4, 0.0, np.inf)
    body = FruitBody(0.027, 0.035, material)
    d_y = body.bioyield_deformation_m[0]
    d = np.linspace(0, 1.5 * d_y, 3001)
    force = np.array([body.step(x, 0.001)[0] for x in d])
    first_drop = int(np.argmax(np.diff(force) < 0))
    assert d[first_drop] == pytest.approx(d_y, rel=0.01)
    assert force[first_drop + 50] < 0.97 * force[first_drop]


def test_residual_set_grows_past_bioyield_and_recovers_partly():
    material = FruitMaterial(3e5, 0.4, 0.5, 3.0, 4e4, 0.0, np.inf)
    small, large = FruitBody(0.027, 0.035, material), FruitBody(0.027, 0.035, material)
    d_y = small.bioyield_deformation_m[0]
    for body, peak in ((small, 0.5 * d_y), (large, 1.8 * d_y)):
        ramp = np.concatenate([np.linspace(0, peak, 200), np.linspace(peak, 0, 200)])
        for x in ramp:
            body.step(x, 0.01)
    assert large.residual_deformation_m(0.0)[0] > 3 * small.residual_deformation_m(0.0)[0]
    assert small.residual_deformation_m(600.0)[0] < small.residual_deformation_m(0.0)[0]
    assert small.residual_deformation_m(1e6)[0] == pytest.approx(small.permanent_set_m(0.5 * d_y)[0])


def test_unloading_ends_with_no_force_at_the_set():
    material = FruitMaterial(3e5, 0.4, 0.0, 3.0, 4e4, 20.0, np.inf)
    body = FruitBody(0.027, 0.035, material)
    d_y = body.bioyield_deformation_m[0]
    for x in np.linspace(0, 1.5 * d_y, 100):
        body.step(x, 0.01)
    set_m = body.permanent_set_m(1.5 * d_y)[0]
    assert body.step(set_m * 0.999, 0.01)[0] == 0.0
    assert body.step(set_m + 0.5 * (1.5 * d_y - set_m), 0.01)[0] > 0.0
