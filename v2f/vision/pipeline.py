"""One frame through the vision pipeline: segment, refine, measure; with the input checks a user needs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from v2f.errors import InputError
from v2f.robot.camera import Intrinsics
from v2f.vision.config import VisionConfig
from v2f.vision.contour import mask_contour, refine_contour
from v2f.vision.measure import Measurement, measure_contour
from v2f.vision.segment import Segmenter


@dataclass
class Detection:
    measurement: Measurement
    contour: np.ndarray  # (n, 2) pixels
    mask: np.ndarray  # the segmenter's mask
    score: float


def check_image(rgb: np.ndarray, intrinsics: Intrinsics, source: str = "image") -> None:
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise InputError(f"{source}: expected an 8-bit RGB image, got shape {rgb.shape} and type {rgb.dtype}")
    if rgb.shape[:2] != (intrinsics.height, intrinsics.width):
        raise InputError(
            f"{source}: size {rgb.shape[1]}x{rgb.shape[0]} does not match the intrinsics' "
            f"{intrinsics.width}x{intrinsics.height}"
        )
    if int(rgb.max()) - int(rgb.min()) < 8:
        raise InputError(f"{source}: the frame is empty (uniform)")


def measure_frame(
    rgb: np.ndarray,
    depth: np.ndarray,
    intrinsics: Intrinsics,
    config: VisionConfig,
    segmenter: Segmenter,
    previous: list[np.ndarray] | None = None,
    source: str = "image",
) -> list[Detection]:
    """Every date the configuration allows, largest first; `previous` holds last frame's contours (a video)."""
    check_image(rgb, intrinsics, source)
    if depth.shape != rgb.shape[:2]:
        raise InputError(f"depth: shape {depth.shape} does not match the image's {rgb.shape[:2]}")
    instances = sorted(segmenter.segment(rgb), key=lambda i: -i.area_px)
    if not instances:
        raise InputError(f"{source}: no date found")
    if len(instances) > 1 and config.multiple == "refuse":
        raise InputError(f"{source}: {len(instances)} dates in view (set multiple=measure to measure each)")
    detections = []
    for k, inst in enumerate(instances):
        prior = _nearest(previous, inst.mask) if previous else None
        if config.refine:
            contour = refine_contour(rgb, inst.mask, config, previous=prior)
        else:
            contour = mask_contour(inst.mask, config.contour_points)
        measurement = measure_contour(contour, inst.mask, depth, intrinsics, config.thickness_ratio, config.harmonics)
        detections.append(Detection(measurement, contour, inst.mask, inst.score))
        if k == 0 and config.multiple == "refuse":
            break
    return detections


def _nearest(contours: list[np.ndarray], mask: np.ndarray) -> np.ndarray | None:
    """The previous contour whose centroid is nearest this mask's, if it is within the mask's size."""
    rows, cols = np.nonzero(mask)
    centre = np.array([cols.mean(), rows.mean()])
    best = min(contours, key=lambda c: np.linalg.norm(c.mean(axis=0) - centre))
    size = np.sqrt(mask.sum())
    return best if np.linalg.norm(best.mean(axis=0) - centre) < 0.5 * size else None
