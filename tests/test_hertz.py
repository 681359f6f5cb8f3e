"""Hertz contact against closed forms and finite differences."""

import numpy as np
import pytest

from v2f.physics import hertz
from v2f.physics.asae import asae_k_from_cos_theta, asae_modulus_one_plate_pa, asae_modulus_two_plate_pa

E_STAR = 1.2e6
R = 0.012


def test_sphere_closed_forms_are_consistent():
    force = np.array([0.1, 0.5, 2.0])
    delta = hertz.sphere_plate_indentation_m(force, R, E_STAR)
    a = hertz.sphere_contact_radius_m(force, R, E_STAR)
    np.testing.assert_allclose(hertz.sphere_plate_force_n(delta, R, E_STAR), force, rtol=1e-12)
    np.testing.assert_allclose(delta, a**2 / R, rtol=1e-12)
    p0 = hertz.peak_pressure_pa(force, a)
    np.testing.assert_allclose(hertz.mean_pressure_pa(force, a), 2.0 / 3.0 * p0, rtol=1e-12)
    # p0 = 2 a E* / (pi R) is the other classical form of the peak pressure.
    np.testing.assert_allclose(p0, 2.0 * a * E_STAR / (np.pi * R), rtol=1e-12)


def test_contact_stiffness_matches_finite_difference():
    delta = np.linspace(1e-5, 2e-3, 7)
    h = 1e-9
    numeric = (hertz.sphere_plate_force_n(delta + h, R, E_STAR) - hertz.sphere_plate_force_n(delta - h, R, E_STAR)) / (
        2 * h
    )
    # dF/d(delta) = 2 E* a, with a = sqrt(R delta).
    np.testing.assert_allclose(numeric, 2.0 * E_STAR * np.sqrt(R * delta), rtol=1e-6)
    ell = (
        hertz.ellipsoid_plate_force_n(delta + h, R, 2 * R, E_STAR)
        - hertz.ellipsoid_plate_force_n(delta - h, R, 2 * R, E_STAR)
    ) / (2 * h)
    force = hertz.ellipsoid_plate_force_n(delta, R, 2 * R, E_STAR)
    np.testing.assert_allclose(ell, 1.5 * force / delta, rtol=1e-6)


def test_effective_modulus():
    assert hertz.effective_modulus_pa(1e6, 0.3) == pytest.approx(1e6 / 0.91)
    two_equal = hertz.effective_modulus_pa(1e6, 0.3, plate_modulus_pa=1e6, plate_poisson_ratio=0.3)
    assert two_equal == pytest.approx(0.5e6 / 0.91)


@pytest.mark.parametrize("stretch", [1.0 + 1e-9, 1.001, 1.01])
def test_ellipsoid_tends_to_sphere(stretch):
    force = np.array([0.3, 1.0, 3.0])
    a, b, delta = hertz.ellipsoid_plate_contact(force, R, R * stretch, E_STAR)
    sphere_r = R * np.sqrt(stretch)
    np.testing.assert_allclose(delta, hertz.sphere_plate_indentation_m(force, sphere_r, E_STAR), rtol=2e-3)
    np.testing.assert_allclose(np.sqrt(a * b), hertz.sphere_contact_radius_m(force, sphere_r, E_STAR), rtol=2e-3)


def test_ellipse_axes_follow_the_flatter_direction():
    a, b, _ = hertz.ellipsoid_plate_contact(1.0, R, 4 * R, E_STAR)
    assert a > b
    # Johnson's approximation b/a ~ (R_minor / R_major)^(2/3), good to a few percent.
    assert b / a == pytest.approx(0.25 ** (2 / 3), rel=0.06)


def test_equivalent_radius_sphere_formula_within_facts_bound():
    # The sphere formulas with the equivalent radius R_e = sqrt(R1 R1') (Johnson 1985, Contact Mechanics, 4.2) stay
    # within a few per cent of the elliptical contact's indentation for R1'/R1 up to 4.
    for ratio in (1.5, 2.0, 4.0):
        exact = hertz.ellipsoid_plate_indentation_m(1.0, R, ratio * R, E_STAR)
        approx = hertz.sphere_plate_indentation_m(1.0, R * np.sqrt(ratio), E_STAR)
        assert abs(approx / exact - 1.0) < 0.03


def test_two_plate_sphere_matches_diameter_form():
    deformation = np.array([2e-4, 1e-3])
    expected = E_STAR * np.sqrt(2 * R) * deformation**1.5 / 3.0
    np.testing.assert_allclose(hertz.two_plate_force_n(deformation, R, R, E_STAR), expected, rtol=1e-9)
    np.testing.assert_allclose(hertz.two_plate_deformation_m(expected, R, R, E_STAR), deformation, rtol=1e-9)


ASAE_TABLE = [(0.0, 1.350), (0.1, 1.347), (0.2, 1.338), (0.3, 1.322), (0.4, 1.299), (0.5, 1.266), (0.6, 1.221),
              (0.7, 1.159), (0.8, 1.069), (0.9, 0.918), (0.95, 0.779)]  # fmt: skip


@pytest.mark.parametrize(("cos_th", "k"), ASAE_TABLE)
def test_asae_k_reproduces_the_standards_table(cos_th, k):
    assert asae_k_from_cos_theta(cos_th) == pytest.approx(k, abs=6e-4)


def test_asae_forms_reduce_to_hertz_for_a_sphere():
    e, nu = 1.5e6, 0.4
    e_star = hertz.effective_modulus_pa(e, nu)
    delta = 5e-4
    one = hertz.sphere_plate_force_n(delta, R, e_star)
    assert asae_modulus_one_plate_pa(one, delta, nu, R, R) == pytest.approx(e, rel=1e-6)
    two = hertz.two_plate_force_n(2 * delta, R, R, e_star)
    assert asae_modulus_two_plate_pa(two, 2 * delta, nu, R, R) == pytest.approx(e, rel=1e-6)


def test_asae_two_plate_inverts_ellipsoid_contact():
    e, nu = 8e5, 0.42
    force = hertz.two_plate_force_n(1e-3, 0.013, 0.025, hertz.effective_modulus_pa(e, nu))
    assert asae_modulus_two_plate_pa(force, 1e-3, nu, 0.013, 0.025) == pytest.approx(e, rel=1e-6)


def test_paper_stage2_stress_closed_form():
    e, nu, y0, eps, a0 = 6e5, 0.4, 0.027, 0.04, 7.4e-4
    expected = 4 / 3 * e / (1 - nu**2) * np.sqrt(y0) * (eps * y0) ** 1.5 / a0
    assert hertz.paper_hertz_stress_pa(e, nu, y0, eps, a0) == pytest.approx(expected, rel=1e-12)
    # Dimensionless in length: the paper's cm and kPa give the same number in kPa.
    in_cm = hertz.paper_hertz_stress_pa(e / 1e3, nu, y0 * 100, eps, a0 * 1e4)
    assert in_cm == pytest.approx(expected / 1e3, rel=1e-12)
