"""Segmenters: each returns the date instances in an RGB image as masks with scores.

`ClassicalSegmenter` (OpenCV, the CPU default) thresholds saturation and darkness: date skins are saturated
(Barhi, Sagai) or dark (Ajwa) while the table, the stand and the shadows are light or grey.
`MaskRCNNSegmenter` (torchvision) is in `maskrcnn/segmenter.py`; `segmenters.py` picks one from the config.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from v2f.vision.config import VisionConfig


@dataclass
class Instance:
    mask: np.ndarray  # (h, w) bool
    score: float

    @property
    def area_px(self) -> int:
        return int(self.mask.sum())


class Segmenter(Protocol):
    def segment(self, rgb: np.ndarray) -> list[Instance]: ...


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def non_maximum_suppression(instances: list[Instance], iou_threshold: float) -> list[Instance]:
    """Keep the best-scoring instance of each group overlapping by more than `iou_threshold`, best first."""
    kept: list[Instance] = []
    for inst in sorted(instances, key=lambda i: -i.score):
        if all(mask_iou(inst.mask, k.mask) <= iou_threshold for k in kept):
            kept.append(inst)
    return kept


class ClassicalSegmenter:
    def __init__(self, config: VisionConfig) -> None:
        self.config = config

    def segment(self, rgb: np.ndarray) -> list[Instance]:
        c = self.config
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).astype(np.float32) / 255.0
        saturation, value = hsv[:, :, 1], hsv[:, :, 2]
        candidate = ((saturation > c.saturation_min) & (value > 0.08)) | (value < c.darkness_max)
        candidate = candidate.astype(np.uint8)
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
        candidate = cv2.morphologyEx(candidate, cv2.MORPH_OPEN, kernel)
        candidate = cv2.morphologyEx(candidate, cv2.MORPH_CLOSE, kernel)
        count, labels, stats, _ = cv2.connectedComponentsWithStats(candidate, connectivity=8)
        instances = []
        h, w = candidate.shape
        for label in range(1, count):
            x, y, bw, bh, area = stats[label]
            if area < c.min_area_px or x == 0 or y == 0 or x + bw >= w or y + bh >= h:
                continue  # too small, or cut by the image border (not measurable)
            mask = labels == label
            filled = _fill_holes(mask)
            # Score: how much the region stands out, saturation or darkness, mapped to [0, 1].
            contrast = max(float(saturation[mask].mean()), 1.0 - float(value[mask].mean()))
            score = float(np.clip(0.5 + contrast, 0.0, 1.0))
            if score >= c.score_threshold:
                instances.append(Instance(filled, score))
        return non_maximum_suppression(instances, c.nms_iou)


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """The mask with its interior holes (specular highlights on a glossy skin) filled."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
    return filled.astype(bool)
