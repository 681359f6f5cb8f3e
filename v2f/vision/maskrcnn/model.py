"""The Mask R-CNN network for dates (two classes) and the image tensors it takes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from v2f.errors import InputError

BACKBONES = ("resnet50", "resnet18")


def require_torchvision():
    try:
        import torchvision
    except ImportError:
        raise InputError("Mask R-CNN needs torchvision: pip install 'v2f[vision]'") from None
    return torchvision


def build_model(backbone: str, image_size: tuple[int, int]):
    """Mask R-CNN with 2 classes (background, date) sized for images of (height, width)."""
    require_torchvision()
    import torch
    from torchvision.models.detection import MaskRCNN
    from torchvision.models.detection.backbone_utils import resnet_fpn_backbone

    height, width = image_size
    # Trainable batch norm: frozen statistics only suit pretrained weights, and from random weights the activations
    # of a frozen-norm ResNet blow up.
    body = resnet_fpn_backbone(
        backbone_name=backbone, weights=None, trainable_layers=5, norm_layer=torch.nn.BatchNorm2d
    )
    return MaskRCNN(body, num_classes=2, min_size=min(height, width), max_size=max(height, width))


def image_tensor(rgb: np.ndarray):
    """(3, h, w) float tensor in [0, 1] of an (h, w, 3) uint8 RGB image."""
    import torch

    return torch.from_numpy(rgb).permute(2, 0, 1).float() / 255.0


def read_state_dict(path: Path, what: str) -> dict:
    """A torch state dict of tensors only (`weights_only`: no code runs), or InputError naming the file."""
    import pickle

    import torch

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError) as exc:
        raise InputError(
            f"{what}: {path}: not a torch checkpoint of tensors ({str(exc).splitlines()[0][:80]})"
        ) from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise InputError(f"{what}: {path}: not a state dict (names to tensors)")
    return state
