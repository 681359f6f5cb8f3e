"""Metric size of a date from its contour, a depth map and the camera: Y0, Z0, A0, V0 and orientation.

The fruit's length axis lies in the plane parallel to the table through its centre: the top of the fruit (the
nearest depth under the mask) less half its thickness (the width times `thickness_ratio`). Back-projecting the
contour onto that plane gives the axis (principal direction) and the centre. Each contour pixel's ray is tangent to
the fruit, so for a body of (near) revolution its closest approach to the axis is the fruit's radius at that point
along the axis: the outline in (position along the axis, signed radius) is the top view without the perspective
bias of an off-axis camera. Z0 is its length, Y0 its width, A0 its area, and V0 = 2/3 A0 Y0 (the paper's volume).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import cv2
import numpy as np
from scipy.optimize import minimize_scalar

from v2f.errors import InputError
from v2f.physics.geometry import paper_volume
from v2f.robot.camera import Intrinsics
from v2f.robot.so3 import dot3, matvec3
from v2f.vision.contour import fourier_smooth, polygon_area


@dataclass(frozen=True)
class Measurement:
    Y0_cm: float
    Z0_cm: float
    A0_cm2: float
    V0_cm3: float
    orientation_deg: float  # of the length axis: in the world's xy-plane with extrinsics, else in the image
    centre_m: tuple[float, float, float]  # fruit centre, world frame with extrinsics, else camera frame
    top_depth_m: float
    area_px: int

    def to_json(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def _plane_points(contour: np.ndarray, intrinsics: Intrinsics, top_camera: np.ndarray, drop_m: float):
    """Contour back-projected onto the plane `drop_m` below the top point, with the plane's up normal; camera frame."""
    if intrinsics.camera_to_world is not None:
        up = np.array(intrinsics.camera_to_world[2, :3], float)  # R^T e_z: the world's up in the camera frame
    else:
        up = np.array([0.0, 0.0, -1.0])
    rays = intrinsics.rays(contour)
    level = dot3(up, top_camera) - drop_m
    scale = level / matvec3(rays, up)
    return rays * scale[:, None], up


def _unit(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)


def _tangent_profile(
    rays: np.ndarray, centre: np.ndarray, axis: np.ndarray, side: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For unit rays from the camera origin: the position along the axis line (through `centre`) of their closest
    approach, and their distance from the axis there, signed by the side of the axis they pass."""
    # Closest points between the lines t r and centre + s axis (r, axis unit vectors).
    b = matvec3(rays, axis)
    d = matvec3(rays, centre)
    e = dot3(centre, axis)
    denom = 1.0 - b**2
    t = (d - b * e) / denom
    s = (b * d - e) / denom
    gap = rays * t[:, None] - (centre + s[:, None] * axis)
    return s, np.linalg.norm(gap, axis=1) * np.sign(matvec3(gap, side))


def _principal_direction(offsets: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The direction of largest spread of points (offsets from their centroid) in the plane normal to `up`: the
    in-plane principal axis, in closed form from the 2x2 covariance (no LAPACK: the same bits on every CPU)."""
    e1 = np.cross(up, [1.0, 0.0, 0.0] if abs(float(up[0])) < 0.9 else [0.0, 1.0, 0.0])
    e1 = e1 / math.hypot(*(float(v) for v in e1))
    e2 = np.cross(up, e1)
    u, v = matvec3(offsets, e1), matvec3(offsets, e2)
    suu, svv, suv = math.fsum(u * u), math.fsum(v * v), math.fsum(u * v)
    angle = 0.5 * math.atan2(2.0 * suv, suu - svv)
    return math.cos(angle) * e1 + math.sin(angle) * e2


def _narrowest_axis(
    rays: np.ndarray, centre: np.ndarray, first_guess: np.ndarray, up: np.ndarray, search_deg: float = 10.0
) -> np.ndarray:
    """The length axis: near the silhouette's principal direction (biased by perspective off the optical axis), the
    direction across which the fruit is narrowest (the minimum-width caliper of a convex outline)."""
    guess = first_guess / math.hypot(*(float(v) for v in first_guess))
    across = np.cross(up, guess)

    def direction(angle: float) -> np.ndarray:
        return math.cos(angle) * guess + math.sin(angle) * across

    def width(angle: float) -> float:
        axis = direction(angle)
        return float(np.ptp(_tangent_profile(rays, centre, axis, np.cross(up, axis))[1]))

    bound = math.radians(search_deg)
    best = minimize_scalar(width, bounds=(-bound, bound), method="bounded", options={"xatol": 1e-4})
    return direction(float(best.x))


def measure_contour(
    contour: np.ndarray,
    mask: np.ndarray,
    depth: np.ndarray,
    intrinsics: Intrinsics,
    thickness_ratio: float,
    harmonics: int = 0,
) -> Measurement:
    """Measure one date; raises InputError when the depth under its mask is missing or invalid.

    With `harmonics` > 0 the extents (Y0, Z0) come from the Fourier-smoothed contour, the area from the contour
    itself: a maximum is biased outward by noise, an integral is not.
    """
    values = depth[mask]
    valid = values[np.isfinite(values) & (values > 0)]
    if valid.size < max(10, 0.5 * values.size):
        raise InputError("depth: missing or invalid under the date's mask (need finite, positive metres)")
    top_depth = float(np.percentile(valid, 1.0))
    rows, cols = np.nonzero(mask & (depth <= top_depth))
    top_camera = intrinsics.rays(np.array([[cols.mean(), rows.mean()]]))[0] * top_depth
    smooth = fourier_smooth(contour, harmonics) if harmonics else contour
    rays = _unit(intrinsics.rays(contour))
    smooth_rays = _unit(intrinsics.rays(smooth))
    width = 0.0
    points, up = _plane_points(contour, intrinsics, top_camera, 0.0)
    for _ in range(4):  # axis height and direction depend on what they measure: a fixed point, a few steps
        centre = points.mean(axis=0)
        axis = _narrowest_axis(smooth_rays, centre, _principal_direction(points - centre, up), up)
        side = np.cross(up, axis)
        along, signed = _tangent_profile(smooth_rays, centre, axis, side)
        width = float(np.ptp(signed))
        # Next estimate: the plane below the top by half the thickness, and the rays' tangent points in it.
        plane, _ = _plane_points(contour, intrinsics, top_camera, 0.5 * thickness_ratio * width)
        points = plane
    length = float(np.ptp(along))
    area = abs(polygon_area(np.stack(_tangent_profile(rays, centre, axis, side), axis=1)))
    if intrinsics.camera_to_world is not None:
        rot, trans = intrinsics.camera_to_world[:3, :3], intrinsics.camera_to_world[:3, 3]
        axis_out = matvec3(rot, axis)
        centre = matvec3(rot, centre) + trans
    else:
        axis_out = axis
    # Orientation of the length axis (an axis, so within +-90 deg).
    orientation = (math.degrees(math.atan2(float(axis_out[1]), float(axis_out[0]))) + 90.0) % 180.0 - 90.0
    return Measurement(
        Y0_cm=width * 100,
        Z0_cm=length * 100,
        A0_cm2=area * 1e4,
        V0_cm3=float(paper_volume(area, width)) * 1e6,
        orientation_deg=orientation,
        centre_m=tuple(float(v) for v in centre),
        top_depth_m=top_depth,
        area_px=int(mask.sum()),
    )


def stereo_depth(
    left_rgb: np.ndarray, right_rgb: np.ndarray, intrinsics: Intrinsics, max_disparity: int = 256
) -> np.ndarray:
    """Depth (m) of a rectified pair by StereoSGBM, Z = f B / d; NaN where the match fails.

    Light smoothness penalties (P1 = 2 b^2, P2 = 8 b^2): OpenCV's usual 8 / 32 pull a dark, low-texture fruit
    (Ajwa) towards the table's disparity, 11 mm too far at 0.21 m in the twin; these keep the nearest-point depth
    within 1.5 mm on all three cultivars. Both images are padded on the left by the disparity range, so SGBM's
    unmatched band lies in the padding and the whole frame gets depth.
    """
    if intrinsics.baseline_m is None:
        raise InputError("intrinsics: baseline_m is needed for stereo depth")
    pad = max_disparity
    left, right = (
        cv2.copyMakeBorder(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), 0, 0, pad, 0, cv2.BORDER_REPLICATE)
        for image in (left_rgb, right_rgb)
    )
    block = 5
    matcher = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=max_disparity,
        blockSize=block,
        P1=2 * block * block,
        P2=8 * block * block,
        uniquenessRatio=5,
        speckleWindowSize=100,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_HH,
    )
    disparity = matcher.compute(left, right)[:, pad:].astype(np.float32) / 16.0
    depth = np.full(disparity.shape, np.nan, np.float32)
    good = disparity > 0.5
    depth[good] = intrinsics.fx * intrinsics.baseline_m / disparity[good]
    return depth
