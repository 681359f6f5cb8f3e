"""A pinhole camera's intrinsics and its pose in the workcell (OpenCV axes: x right, y down, z forward)."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from v2f.errors import InputError

MAX_IMAGE_SIDE_PX = 100_000
# A focal length in pixels over the image side: 0.05 is a ~170 degree fisheye, 50 a ~1 degree telescope.
FOCAL_PER_SIDE = (0.05, 50.0)
MAX_BASELINE_M = 2.0  # a stereo rig on a bench, not a survey
# The ZED's capture modes (side-by-side frame of two eyes, each this size).
ZED_RESOLUTIONS = {"2K": (2208, 1242), "FHD": (1920, 1080), "HD": (1280, 720), "VGA": (672, 376)}


def is_rigid(pose: np.ndarray) -> bool:
    """A finite 4x4 rigid transform: an orthonormal rotation with determinant +1 (to 1e-3) and a last row 0 0 0 1."""
    pose = np.asarray(pose, float)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        return False
    rotation = pose[:3, :3]
    if np.abs(rotation).max() > 1.0 + 1e-3:  # no entry of a rotation exceeds 1 (and no product below overflows)
        return False
    return bool(
        np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-3)
        and np.linalg.det(rotation) > 0
        and np.allclose(pose[3], [0, 0, 0, 1])
    )


@dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    baseline_m: float | None = None
    camera_to_world: np.ndarray | None = None  # 4x4, OpenCV camera axes; None: the camera looks straight down

    @classmethod
    def from_json(cls, data: dict, source: str = "intrinsics") -> Intrinsics:
        def number(key: str) -> float:
            if key not in data:
                raise InputError(f"{source}: missing {key}")
            value = data[key]
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value):
                raise InputError(f"{source}: {key} must be a finite number, got {value!r}")
            return float(value)

        values = {k: number(k) for k in ("fx", "fy", "cx", "cy")}
        size = {k: number(k) for k in ("width", "height")}
        if any(v != int(v) or not 0 < v <= MAX_IMAGE_SIDE_PX for v in size.values()):
            raise InputError(f"{source}: width and height must be whole numbers of pixels in (0, {MAX_IMAGE_SIDE_PX}]")
        side = max(size.values())
        low, high = FOCAL_PER_SIDE
        for key in ("fx", "fy"):
            if not low * side <= values[key] <= high * side:
                raise InputError(
                    f"{source}: {key} {values[key]:g} px is not a camera's focal length for a {side:g} px image "
                    f"(expected {low:g} to {high:g} x the image side)"
                )
        if not (0 <= values["cx"] <= size["width"] and 0 <= values["cy"] <= size["height"]):
            raise InputError(
                f"{source}: the principal point ({values['cx']:g}, {values['cy']:g}) lies outside the image"
            )
        pose = None
        camera = data.get("depth_camera")
        extrinsics = data.get("extrinsics", {})
        if not isinstance(extrinsics, dict):
            raise InputError(f"{source}: extrinsics must be an object of cameras")
        if isinstance(camera, str) and camera in extrinsics:
            entry = extrinsics[camera]
            try:
                pose = np.asarray(entry["camera_to_world"], float)
            except (KeyError, TypeError, ValueError):
                raise InputError(f"{source}: extrinsics of {camera} need a camera_to_world 4x4 matrix") from None
            if pose.shape != (4, 4) or not np.isfinite(pose).all():
                raise InputError(f"{source}: extrinsics of {camera} must be a finite 4x4 matrix")
            if not is_rigid(pose):
                raise InputError(f"{source}: extrinsics of {camera} are not a rigid transform (rotation and offset)")
        baseline = number("baseline_m") if data.get("baseline_m") is not None else None
        if baseline is not None and not 0 < baseline <= MAX_BASELINE_M:
            raise InputError(f"{source}: baseline_m must lie in (0, {MAX_BASELINE_M:g}] m, got {baseline}")
        return cls(**values, **{k: int(v) for k, v in size.items()}, baseline_m=baseline, camera_to_world=pose)

    def rays(self, points_xy: np.ndarray) -> np.ndarray:
        """Camera-frame rays (z = 1) through pixel positions (x right, y down, integers at pixel centres)."""
        u, v = points_xy[:, 0] + 0.5, points_xy[:, 1] + 0.5
        return np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], axis=1)
