"""The virtual lab: detector against injected truth, determinism, calibration to the paper's scale."""

import dataclasses

import numpy as np
import pytest

from v2f.lab.compression import CompressionTestConfig, run_compression_tests
from v2f.lab.dataset import make_dataset
from v2f.lab.detect import detect_points
from v2f.lab.sampling import draw_fruit, material_of, sample_rng
from v2f.physics.fruit import FruitBody


@pytest.mark.parametrize("noise_n", [0.0, 0.002, 0.004, 0.006])
def test_detector_recovers_injected_bioyield(noise_n):
    config = dataclasses.replace(CompressionTestConfig(), load_cell_noise_n=noise_n)
    rng = np.random.default_rng(7)
    fruits = [draw_fruit(rng, c, "Normal") for c in ("Ajwa", "Barhi", "Sagai") for _ in range(3)]
    body = FruitBody([f.width_m for f in fruits], [f.length_m for f in fruits], material_of(fruits))
    curves, truth = run_compression_tests(body, config, [np.random.default_rng(i) for i in range(len(fruits))])
    for i, curve in enumerate(curves):
        points = detect_points(curve)
        # The injected bioyield sits at the model's critical deformation, give or take the skin and rate terms.
        assert truth[i, 0] == pytest.approx(body.bioyield_deformation_m[i], rel=0.1)
        assert points.bioyield.deformation_m == pytest.approx(truth[i, 0], rel=0.05)
        assert points.bioyield.force_n == pytest.approx(truth[i, 1], rel=0.05)
        assert points.linear_limit.deformation_m < points.bioyield.deformation_m
        assert points.rupture is not None
        assert points.rupture.deformation_m == pytest.approx(body.rupture_deformation_m[i], rel=0.05)


def test_same_seed_same_dataset_and_prefix_property():
    a = make_dataset(12, seed=5)
    b = make_dataset(12, seed=5)
    assert a.equals(b)
    assert make_dataset(6, seed=5).equals(a.iloc[:6].reset_index(drop=True))
    assert not make_dataset(12, seed=6).equals(a)


def test_sample_draw_depends_on_seed_and_index_only():
    assert draw_fruit(sample_rng(3, 10)) == draw_fruit(sample_rng(3, 10))
    assert draw_fruit(sample_rng(3, 10)) != draw_fruit(sample_rng(3, 11))


@pytest.fixture(scope="module")
def lab_frame():
    return make_dataset(270, seed=11)


def test_calibrated_to_the_papers_scale(lab_frame):
    frame = lab_frame
    # Table I's mean-predictor RMSE is about 1.5 kPa: the spread of the target is of that order.
    assert 0.8 < frame["stress_y_kPa"].std() < 2.5
    normal = frame[frame.hydration_state == "Normal"]
    force = (normal.stress_y_kPa * normal.A0_cm2 * 0.1).groupby(normal.date_type).mean()
    assert force["Ajwa"] > force["Barhi"] > force["Sagai"]  # the paper's Table III order


def test_labels_come_from_the_detector_and_track_the_truth(lab_frame):
    frame = lab_frame
    ratio = frame["stress_y_kPa"] / frame["truth_stress_y_kPa"]
    assert ratio.median() == pytest.approx(1.0, abs=0.02)
    assert (ratio.sub(1).abs() < 0.05).mean() > 0.95
    assert not np.allclose(frame["stress_y_kPa"], frame["truth_stress_y_kPa"])
    np.testing.assert_allclose(frame["V0_cm3"], 2 / 3 * frame["A0_cm2"] * frame["Y0_cm"], rtol=1e-5)
