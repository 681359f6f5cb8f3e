import numpy as np
import pytest

from v2f.physics import geometry, slip


def test_paper_coulomb_figure():
    # The paper: mu_s = 0.3 and a 9 g date need about 0.15 N per finger.
    assert slip.coulomb_min_grip_force_n(0.009, 0.3) == pytest.approx(0.147, abs=0.002)


def test_slip_margin_is_one_at_the_minimum():
    f_min = slip.coulomb_min_grip_force_n(0.012, 0.4, 2.0)
    assert slip.slip_margin(f_min, 0.012, 0.4, 2.0) == pytest.approx(1.0)
    assert slip.slip_margin(2 * f_min, 0.012, 0.4, 2.0) == pytest.approx(2.0)


def test_paper_volume_equals_prolate_spheroid():
    y0, z0 = 0.027, 0.035
    area = geometry.projected_area_m2(y0, z0)
    assert geometry.paper_volume(area, y0) == pytest.approx(geometry.prolate_volume_m3(y0, z0), rel=1e-12)


def test_pinch_radii_of_a_sphere():
    r1, r1p = geometry.pinch_radii_m(0.02, 0.02)
    assert r1 == pytest.approx(0.01)
    assert r1p == pytest.approx(0.01)
    assert geometry.equivalent_radius_m(0.02, 0.04) == pytest.approx(np.sqrt(0.01 * 0.04))
