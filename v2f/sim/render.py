"""Offscreen rendering of the stereo pair: RGB, metric depth and the date's ground-truth mask, plus intrinsics."""

from __future__ import annotations

import mujoco
import numpy as np

import v2f.sim  # noqa: F401  (GL backend first)
from v2f.sim.scene import CAMERAS, Twin


def camera_intrinsics(twin: Twin) -> dict:
    """Pinhole intrinsics of both cameras, the baseline and the camera-to-world extrinsics (OpenCV axes)."""
    c = twin.config
    cameras = {}
    for name, cam_id in zip(CAMERAS, twin.ids.cameras, strict=True):
        rot_mujoco = twin.data.cam_xmat[cam_id].reshape(3, 3)
        # MuJoCo cameras look along -z with y up; OpenCV's look along +z with y down.
        rot_cv = rot_mujoco @ np.diag([1.0, -1.0, -1.0])
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rot_cv, twin.data.cam_xpos[cam_id]
        cameras[name] = {"camera_to_world": pose.round(9).tolist()}
    return {
        "model": "pinhole",
        "width": c.camera_width,
        "height": c.camera_height,
        "fx": c.camera_fx,
        "fy": c.camera_fy,
        "cx": c.camera_cx,
        "cy": c.camera_cy,
        "baseline_m": c.camera_baseline_m,
        "depth_camera": CAMERAS[0],
        "depth_units": "m, along the optical axis",
        "extrinsics": cameras,
    }


class StereoRenderer:
    """One offscreen context at the cameras' resolution; collision geoms and sites are hidden."""

    def __init__(self, twin: Twin) -> None:
        self.twin = twin
        self.renderer = mujoco.Renderer(twin.model, twin.config.camera_height, twin.config.camera_width)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = [1, 1, 1, 0, 0, 0]
        self.option.sitegroup[:] = [0] * 6

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> StereoRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _render(self, camera: str, kind: str) -> np.ndarray:
        r = self.renderer
        r.disable_depth_rendering()
        r.disable_segmentation_rendering()
        if kind == "depth":
            r.enable_depth_rendering()
        elif kind == "segmentation":
            r.enable_segmentation_rendering()
        r.update_scene(self.twin.data, camera=camera, scene_option=self.option)
        return r.render()

    def rgb(self, camera: str = CAMERAS[0]) -> np.ndarray:
        return self._render(camera, "rgb").copy()

    def depth(self, camera: str = CAMERAS[0]) -> np.ndarray:
        return self._render(camera, "depth").astype(np.float32)

    def mask(self, camera: str = CAMERAS[0]) -> np.ndarray:
        seg = self._render(camera, "segmentation")
        return (seg[:, :, 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[:, :, 0] == self.twin.ids.date_visual)
