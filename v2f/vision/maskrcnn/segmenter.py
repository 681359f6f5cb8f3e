"""Mask R-CNN as a `Segmenter`, loaded from a `v2f vision train` checkpoint."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from v2f.errors import InputError
from v2f.io import read_json
from v2f.vision.config import VisionConfig
from v2f.vision.maskrcnn.model import build_model, image_tensor, read_state_dict
from v2f.vision.segment import Instance, non_maximum_suppression


class MaskRCNNSegmenter:
    def __init__(self, model, config: VisionConfig) -> None:
        self.model = model.eval()
        self.config = config

    @classmethod
    def from_checkpoint(cls, config: VisionConfig) -> MaskRCNNSegmenter:

        path = Path(config.maskrcnn_weights)
        if path.is_dir():
            path = path / "best.pt"
        if not path.is_file() or not path.with_suffix(".json").is_file():
            raise InputError(f"maskrcnn_weights: {path}: no checkpoint (train one with `v2f vision train`)")
        meta = read_json(path.with_suffix(".json"), "checkpoint metadata")
        try:
            model = build_model(meta["train"]["backbone"], tuple(meta["image_size"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"maskrcnn_weights: {path}: metadata without a backbone and image size ({exc})") from None
        state = read_state_dict(path, "maskrcnn_weights")
        try:
            model.load_state_dict(state)
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"maskrcnn_weights: {path}: not a compatible checkpoint ({exc})") from None
        return cls(model, config)

    def segment(self, rgb: np.ndarray) -> list[Instance]:
        import torch

        with torch.no_grad():
            (output,) = self.model([image_tensor(rgb)])
        instances = [
            Instance(mask=(m[0] > 0.5).numpy(), score=float(s))
            for m, s in zip(output["masks"], output["scores"], strict=True)
            if float(s) >= self.config.score_threshold
        ]
        instances = [i for i in instances if i.area_px >= self.config.min_area_px]
        return non_maximum_suppression(instances, self.config.nms_iou)
