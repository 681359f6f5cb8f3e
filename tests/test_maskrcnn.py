"""A CI-sized Mask R-CNN run on tiny twin renders: the loss falls, checkpoints load, outputs are well formed."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torchvision")

from v2f.vision.config import VisionConfig
from v2f.vision.maskrcnn.segmenter import MaskRCNNSegmenter
from v2f.vision.maskrcnn.training import LOSS_NAMES, TrainConfig, train
from v2f.vision.segment import Instance

pytestmark = pytest.mark.slow  # trains a Mask R-CNN


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("maskrcnn")
    config = TrainConfig(backbone="resnet18", n_images=6, epochs=4, image_scale=0.25, patience=10, seed=1)
    return out, train(config, out, progress=False)


def test_training_lowers_the_loss_and_logs_every_component(trained):
    out, history = trained
    assert len(history) == 4
    first, last = history[0], history[-1]
    train_total = [sum(row[f"train_{k}"] for k in LOSS_NAMES) for row in (first, last)]
    assert train_total[1] < 0.7 * train_total[0]
    assert all(np.isfinite(row[f"{split}_{k}"]) for row in history for split in ("train", "val") for k in LOSS_NAMES)
    header = (out / "history.csv").read_text().splitlines()[0].split(",")
    assert {f"train_{k}" for k in LOSS_NAMES} <= set(header)
    meta = json.loads((out / "best.pt").with_suffix(".json").read_text())
    assert meta["train"]["mask_loss_weight"] == 1.5 and meta["train"]["learning_rate"] == 0.001


def test_checkpoint_gives_a_segmenter_with_well_formed_outputs(trained):
    out, _ = trained
    segmenter = MaskRCNNSegmenter.from_checkpoint(
        VisionConfig(maskrcnn_weights=str(out), score_threshold=0.0, min_area_px=0)
    )
    rgb = np.random.default_rng(0).integers(0, 255, (94, 168, 3)).astype(np.uint8)
    instances = segmenter.segment(rgb)
    for inst in instances:
        assert isinstance(inst, Instance)
        assert inst.mask.shape == rgb.shape[:2] and inst.mask.dtype == bool
        assert 0.0 <= inst.score <= 1.0
    scores = [i.score for i in instances]
    assert scores == sorted(scores, reverse=True)


def test_missing_checkpoint_is_a_clear_error(tmp_path):
    from v2f.errors import InputError

    with pytest.raises(InputError, match="no checkpoint"):
        MaskRCNNSegmenter.from_checkpoint(VisionConfig(maskrcnn_weights=str(tmp_path)))
