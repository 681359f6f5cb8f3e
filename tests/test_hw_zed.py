"""The ZED driver without the SDK: OpenCV capture of a side-by-side stream, the factory calibration file,
rectification and StereoSGBM depth, checked against the twin's rendered ground truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from v2f.errors import InputError
from v2f.hw.zed import CameraFault, StereoCalibration, ZedCamera, write_zed_conf
from v2f.sim.backend import SimCamera, SimWorld
from v2f.sim.config import SceneConfig
from v2f.sim.snapshot import make_twin
from v2f.vision.config import VisionConfig
from v2f.vision.measure import stereo_depth
from v2f.vision.pipeline import measure_frame
from v2f.vision.segmenters import make_segmenter


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Three identical side-by-side frames of a twin scene as a PNG sequence, its calibration and the truth."""
    out = tmp_path_factory.mktemp("zed")
    world = SimWorld(make_twin(SceneConfig(pad_friction=0.5), "Ajwa", "Normal", 3))
    camera = SimCamera(world.twin)
    frame = camera.observe()
    mask = camera.renderer.mask()
    camera.disconnect()
    side_by_side = cv2.cvtColor(np.hstack([frame.left, frame.right]), cv2.COLOR_RGB2BGR)
    for k in range(3):
        cv2.imwrite(str(out / f"frame_{k:03d}.png"), side_by_side)
    write_zed_conf(out / "SN1.conf", frame.intrinsics, "VGA")
    return out, frame, mask


def test_zed_depth_and_measurement_match_the_twin(recorded):
    out, truth, mask = recorded
    zed = ZedCamera(
        str(out / "frame_%03d.png"),
        out / "SN1.conf",
        stereo_depth,
        "VGA",
        truth.intrinsics.camera_to_world,
        flush_frames=0,
    )
    zed.connect()
    frame = zed.observe()
    zed.disconnect()
    k = frame.intrinsics
    assert (k.width, k.height) == (672, 376)
    assert [k.fx, k.fy, k.cx, k.cy] == pytest.approx([366.0, 366.0, 336.0, 188.0], rel=1e-4)
    assert k.baseline_m == pytest.approx(0.063)
    # An ideal pinhole pair: rectification changes (almost) nothing.
    assert np.abs(frame.left.astype(int) - truth.left).mean() < 1.0
    valid = mask & np.isfinite(frame.depth)
    assert valid.mean() / mask.mean() > 0.8
    # The nearest point under the mask (what the measurement uses) within 2 mm of the renderer's depth.
    assert np.percentile(frame.depth[valid], 1) == pytest.approx(np.percentile(truth.depth[mask], 1), abs=2e-3)
    vision = VisionConfig()
    segmenter = make_segmenter(vision)
    (stereo, *_) = measure_frame(frame.left, frame.depth, k, vision, segmenter)
    (rendered, *_) = measure_frame(truth.left, truth.depth, truth.intrinsics, vision, segmenter)
    assert stereo.measurement.Y0_cm == pytest.approx(rendered.measurement.Y0_cm, rel=0.02)
    assert np.allclose(stereo.measurement.centre_m, rendered.measurement.centre_m, atol=2e-3)


def test_zed_rejects_a_frame_of_the_wrong_size_and_a_bad_calibration(recorded, tmp_path):
    out, _, _ = recorded
    cv2.imwrite(str(tmp_path / "frame_000.png"), np.zeros((376, 672, 3), np.uint8))  # one camera, not two
    zed = ZedCamera(str(tmp_path / "frame_%03d.png"), out / "SN1.conf", stereo_depth, "VGA", flush_frames=0)
    zed.connect()
    with pytest.raises(CameraFault, match="expected a side-by-side 1344x376"):
        zed.observe()
    zed.disconnect()
    (tmp_path / "bad.conf").write_text("[LEFT_CAM_VGA]\nfx=1\n")
    with pytest.raises(InputError, match=r"bad\.conf: not a ZED calibration file for VGA"):
        StereoCalibration.from_zed_conf(tmp_path / "bad.conf", "VGA")
    with pytest.raises(CameraFault, match="cannot open"):
        ZedCamera(str(tmp_path / "none_%03d.png"), out / "SN1.conf", stereo_depth, "VGA").connect()


def test_zed_calibration_file_units_and_rotation(tmp_path):
    conf = tmp_path / "SN2.conf"
    conf.write_text(
        "[LEFT_CAM_HD]\nfx=700\nfy=701\ncx=640\ncy=360\nk1=-0.17\nk2=0.02\n"
        "[RIGHT_CAM_HD]\nfx=699\nfy=700\ncx=641\ncy=359\nk1=-0.17\nk2=0.02\n"
        "[STEREO]\nBaseline=119.9\nTY=0.2\nTZ=-0.1\nCV_HD=0.002\nRX_HD=0.001\nRZ_HD=-0.0005\n"
    )
    c = StereoCalibration.from_zed_conf(conf, "HD")
    assert c.size == (1280, 720)
    assert c.translation_m == pytest.approx([-0.1199, 0.0002, -0.0001])
    assert c.left_distortion[:2] == pytest.approx([-0.17, 0.02])
    expected, _ = cv2.Rodrigues(np.array([0.001, 0.002, -0.0005]))
    assert np.allclose(c.rotation, expected)
