"""The segmenter a `VisionConfig` names: the classical one, or Mask R-CNN from its checkpoint."""

from __future__ import annotations

from v2f.vision.config import VisionConfig
from v2f.vision.maskrcnn.segmenter import MaskRCNNSegmenter
from v2f.vision.segment import ClassicalSegmenter, Segmenter


def make_segmenter(config: VisionConfig) -> Segmenter:
    if config.segmenter == "maskrcnn":
        return MaskRCNNSegmenter.from_checkpoint(config)
    return ClassicalSegmenter(config)


def default_segmenters(config: VisionConfig) -> dict[str, Segmenter]:
    segmenters: dict[str, Segmenter] = {"classical": ClassicalSegmenter(config)}
    if config.maskrcnn_weights:
        segmenters["maskrcnn"] = MaskRCNNSegmenter.from_checkpoint(config)
    return segmenters
