"""A pinhole camera's intrinsics and its pose in the workcell (OpenCV axes: x right, y down, z forward)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from v2f.errors import InputError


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
        try:
            values = {k: float(data[k]) for k in ("fx", "fy", "cx", "cy")}
            size = {k: int(data[k]) for k in ("width", "height")}
        except KeyError as exc:
            raise InputError(f"{source}: missing {exc.args[0]}") from None
        except (TypeError, ValueError):
            raise InputError(f"{source}: fx, fy, cx, cy, width and height must be numbers") from None
        if values["fx"] <= 0 or values["fy"] <= 0 or size["width"] <= 0 or size["height"] <= 0:
            raise InputError(f"{source}: focal lengths and image size must be positive")
        pose = None
        camera = data.get("depth_camera")
        extrinsics = data.get("extrinsics", {})
        if camera in extrinsics:
            pose = np.asarray(extrinsics[camera]["camera_to_world"], float)
            if pose.shape != (4, 4):
                raise InputError(f"{source}: extrinsics of {camera} must be a 4x4 matrix")
        baseline = data.get("baseline_m")
        return cls(**values, **size, baseline_m=float(baseline) if baseline else None, camera_to_world=pose)

    def rays(self, points_xy: np.ndarray) -> np.ndarray:
        """Camera-frame rays (z = 1) through pixel positions (x right, y down, integers at pixel centres)."""
        u, v = points_xy[:, 0] + 0.5, points_xy[:, 1] + 0.5
        return np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], axis=1)
