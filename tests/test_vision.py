"""Vision against independent truth: the renderer's masks and meshes, closed-form ellipsoid silhouettes, and a
synthetic stereo pair of known disparity."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from v2f.cli import main
from v2f.robot.camera import Intrinsics
from v2f.sim.config import SceneConfig
from v2f.sim.render import StereoRenderer, camera_intrinsics
from v2f.sim.snapshot import make_twin, render_to_dir
from v2f.vision.config import VisionConfig
from v2f.vision.contour import contour_mask, mask_contour, refine_contour
from v2f.vision.measure import measure_contour, stereo_depth
from v2f.vision.pipeline import measure_frame
from v2f.vision.segment import ClassicalSegmenter, mask_iou

CONFIG = VisionConfig()


def _rendered(cultivar: str, seed: int, **scene):
    twin = make_twin(SceneConfig(**scene), cultivar, "Normal", seed)
    with StereoRenderer(twin) as renderer:
        return twin, renderer.rgb(), renderer.depth(), renderer.mask(), Intrinsics.from_json(camera_intrinsics(twin))


def test_classical_segmentation_and_measurement_against_the_renderer():
    """Three fruits per cultivar: IoU with the rendered mask; the issue's targets on the median errors of the nine."""
    errors = []
    for cultivar in ("Ajwa", "Barhi", "Sagai"):
        for seed in (11, 12, 13):
            twin, rgb, depth, truth, intrinsics = _rendered(cultivar, seed)
            (detection,) = measure_frame(rgb, depth, intrinsics, CONFIG, ClassicalSegmenter(CONFIG))
            assert mask_iou(contour_mask(detection.contour, truth.shape), truth) > 0.97
            mesh, m = twin.date.mesh, detection.measurement
            y0_mm, z0_mm = abs(m.Y0_cm - mesh.width_m * 100) * 10, abs(m.Z0_cm - mesh.length_m * 100) * 10
            errors.append([y0_mm, z0_mm, abs(m.A0_cm2 / (mesh.projected_area_m2() * 1e4) - 1) * 100])
            assert np.allclose(m.centre_m[:2], twin.data.xpos[twin.ids.date_body][:2], atol=1e-3)
    y0, z0, a0 = np.median(errors, axis=0)
    assert y0 <= 0.3 and z0 <= 0.3 and a0 <= 2.0, errors
    assert np.max(errors, axis=0)[:2].max() < 1.0, errors


def test_refined_contour_stays_within_the_band():
    _, rgb, _, _, _ = _rendered("Sagai", 3)
    mask = ClassicalSegmenter(CONFIG).segment(rgb)[0].mask
    start = mask_contour(mask, CONFIG.contour_points)
    refined = refine_contour(rgb, mask, replace(CONFIG, edge_prior_px=50.0))  # no pull towards the start
    assert np.linalg.norm(refined - start, axis=1).max() <= CONFIG.band_px + 1e-9


def test_temporal_prior_steadies_a_noisy_frame():
    """Frame-to-frame jitter: a noisy frame's contour stays closer to the previous frame's with the prior."""
    _, rgb, _, _, _ = _rendered("Barhi", 5)
    mask = ClassicalSegmenter(CONFIG).segment(rgb)[0].mask
    previous = refine_contour(rgb, mask, CONFIG)
    noisy = np.clip(rgb + np.random.default_rng(0).normal(0, 60, rgb.shape), 0, 255).astype(np.uint8)
    alone = refine_contour(noisy, mask, replace(CONFIG, temporal_weight=0.0))
    with_prior = refine_contour(noisy, mask, replace(CONFIG, temporal_weight=0.8), previous=previous)
    jitter_alone = np.linalg.norm(alone - previous, axis=1).mean()
    jitter_prior = np.linalg.norm(with_prior - previous, axis=1).mean()
    assert jitter_prior < 0.5 * jitter_alone


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ellipsoid_silhouette(k: Intrinsics, centre_world, semi_axes, rot_fruit, n: int = 720) -> np.ndarray:
    """Exact image contour of an ellipsoid: the conic r^T (A c c^T A - (c^T A c - 1) A) r = 0 of tangent rays."""
    pose = k.camera_to_world
    rot = pose[:3, :3].T
    c = rot @ (np.asarray(centre_world) - pose[:3, 3])
    a = rot @ rot_fruit @ np.diag(1.0 / np.asarray(semi_axes) ** 2) @ rot_fruit.T @ rot.T
    cone = a @ np.outer(c, c) @ a - (c @ a @ c - 1.0) * a
    camera = np.array([[k.fx, 0, k.cx], [0, k.fy, k.cy], [0, 0, 1.0]])
    conic = np.linalg.inv(camera).T @ cone @ np.linalg.inv(camera)
    centre_px = np.array([k.fx * c[0] / c[2] + k.cx, k.fy * c[1] / c[2] + k.cy, 1.0])
    points = []
    for theta in np.linspace(0, 2 * np.pi, n, endpoint=False):
        d = np.array([np.cos(theta), np.sin(theta), 0.0])
        qa, qb, qc = d @ conic @ d, 2 * centre_px @ conic @ d, centre_px @ conic @ centre_px
        t = max(np.roots([qa, qb, qc]).real)
        q = centre_px + t * d
        points.append([q[0] - 0.5, q[1] - 0.5])  # projection coordinates -> pixel-centre coordinates
    return np.array(points)


# On the optical axis the method is exact to the pixel grid; 0.05 m off axis (13 deg) the tips' rays, tangent above
# the axis, lengthen Z0 by up to 0.3 mm.
@pytest.mark.parametrize(
    "yaw_deg,offset_m,tolerance_cm", [(0.0, 0.0, 0.01), (30.0, 0.0, 0.01), (-60.0, 0.01, 0.015), (25.0, -0.05, 0.04)]
)
def test_measurement_of_an_exact_ellipsoid_silhouette(yaw_deg, offset_m, tolerance_cm):
    pose = np.eye(4)
    pose[:3, :3] = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # looking straight down
    pose[:3, 3] = [0.55, 0.0, 1.01]  # the camera over the origin of the offsets
    k = Intrinsics(fx=366.0, fy=366.0, cx=336.0, cy=188.0, width=672, height=376, camera_to_world=pose)
    semi = (0.0175, 0.0125, 0.0125)
    centre = np.array([0.55, offset_m, 0.80])
    contour = _ellipsoid_silhouette(k, centre, semi, _rot_z(np.radians(yaw_deg)))
    mask = contour_mask(contour, (376, 672))
    depth = np.full(mask.shape, np.nan, np.float32)
    depth[mask] = 1.01 - (centre[2] + semi[2])
    m = measure_contour(contour, mask, depth, k, thickness_ratio=1.0)
    assert m.Z0_cm == pytest.approx(3.5, abs=tolerance_cm)
    assert m.Y0_cm == pytest.approx(2.5, abs=tolerance_cm)
    assert m.A0_cm2 == pytest.approx(np.pi * 1.75 * 1.25, rel=0.005)
    assert m.orientation_deg == pytest.approx(yaw_deg, abs=2.0)


def test_stereo_sgbm_depth_of_a_synthetic_pair():
    rng = np.random.default_rng(0)
    k = Intrinsics(fx=366.0, fy=366.0, cx=336.0, cy=188.0, width=672, height=376, baseline_m=0.063)
    texture = rng.integers(0, 255, (376, 800, 3)).astype(np.uint8)
    import cv2

    texture = cv2.GaussianBlur(texture, (0, 0), 1.0)
    depth_m = 0.2
    disparity = k.fx * k.baseline_m / depth_m  # 115.29 px
    shift = round(disparity)
    # A point at texture column c is at x = c in the left image and x = c - shift in the right.
    left = np.ascontiguousarray(texture[:, :672])
    right = np.ascontiguousarray(texture[:, shift : shift + 672])
    measured = stereo_depth(left, right, k)
    central = measured[50:-50, 300:-50]
    assert np.nanmedian(central) == pytest.approx(k.fx * k.baseline_m / shift, rel=0.01)
    assert np.isfinite(central).mean() > 0.9


@pytest.fixture(scope="module")
def rendered_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("render")
    render_to_dir(make_twin(SceneConfig(), "Barhi", "Normal", 9), 9, out)
    return out


def test_vision_measure_cli_writes_the_dataset_names(rendered_dir, capsys):
    d = rendered_dir
    images = ["--left", str(d / "rgb_left.png"), "--depth", str(d / "depth.npy")]
    assert main(["vision", "measure", *images, "--intrinsics", str(d / "intrinsics.json")]) == 0
    measured = json.loads(capsys.readouterr().out)
    truth = json.loads((d / "truth.json").read_text())
    for key, tol in (("Y0_cm", 0.06), ("Z0_cm", 0.06), ("A0_cm2", 0.2), ("V0_cm3", 0.6)):
        assert measured[key] == pytest.approx(truth[key], abs=tol)


def test_vision_measure_cli_refuses_bad_input(rendered_dir, tmp_path, capsys):
    import cv2

    d = rendered_dir
    args = ["--intrinsics", str(d / "intrinsics.json"), "--depth", str(d / "depth.npy")]
    (tmp_path / "junk.png").write_bytes(b"not a png")
    rgb = cv2.imread(str(d / "rgb_left.png"))
    cv2.imwrite(str(tmp_path / "empty.png"), np.full_like(rgb, 200))
    cv2.imwrite(str(tmp_path / "small.png"), rgb[:100, :100])
    table = rgb.copy()
    table[:] = np.median(rgb.reshape(-1, 3), axis=0)
    table += np.random.default_rng(0).integers(0, 12, table.shape).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "table.png"), table)
    two = rgb.copy()
    mask = cv2.imread(str(d / "mask.png"), cv2.IMREAD_GRAYSCALE) > 0
    rows, cols = np.nonzero(mask)
    two[rows - 100, cols] = rgb[rows, cols]
    cv2.imwrite(str(tmp_path / "two.png"), two)
    np.save(tmp_path / "nan.npy", np.full(mask.shape, np.nan, np.float32))
    good = ["--left", str(d / "rgb_left.png"), "--intrinsics", str(d / "intrinsics.json")]
    cases = [
        (["--left", str(tmp_path / "junk.png"), *args], "not a readable image"),
        (["--left", str(d / "mask.png"), *args], "expected a colour image"),
        (["--left", str(tmp_path / "small.png"), *args], "does not match the intrinsics"),
        (["--left", str(tmp_path / "empty.png"), *args], "empty"),
        (["--left", str(tmp_path / "table.png"), *args], "no date found"),
        (["--left", str(tmp_path / "two.png"), *args], "2 dates in view"),
        ([*good, "--depth", str(tmp_path / "nan.npy")], "depth: missing or invalid"),
        (good, "--right or --depth"),
    ]
    for argv, message in cases:
        assert main(["vision", "measure", *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert main(["vision", "measure", "--left", str(tmp_path / "two.png"), *args, "--set", "multiple=measure"]) == 0
    assert len(json.loads(capsys.readouterr().out)) == 2
