"""Training Mask R-CNN on the twin's renders: every loss component logged per epoch, best.pt (lowest validation
loss) and last.pt kept, early stopping."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from v2f.errors import InputError
from v2f.io import atomic_write, atomic_write_json, atomic_write_text
from v2f.vision.maskrcnn.model import BACKBONES, build_model, image_tensor, read_state_dict, require_torchvision
from v2f.vision.synthetic import render_training_set

GRADIENT_CLIP = 10.0
LOSS_NAMES = ("loss_classifier", "loss_box_reg", "loss_mask", "loss_objectness", "loss_rpn_box_reg")


@dataclass(frozen=True)
class TrainConfig:
    backbone: str = "resnet50"
    n_images: int = 200
    epochs: int = 100
    batch_size: int = 2
    learning_rate: float = 0.001
    momentum: float = 0.9
    weight_decay: float = 0.0005
    mask_loss_weight: float = 1.5
    patience: int = 5
    validation_fraction: float = 0.2
    image_scale: float = 1.0  # renders are resized by this factor (small for quick runs)
    seed: int = 0
    init_weights: str = ""  # a local state dict (e.g. COCO); heads that do not fit are skipped

    def __post_init__(self) -> None:
        if self.backbone not in BACKBONES:
            raise InputError(f"--backbone: expected one of {', '.join(BACKBONES)}, got {self.backbone!r}")
        if self.n_images < 2 or self.epochs < 1 or self.batch_size < 1:
            raise InputError("--n-images must be at least 2, --epochs and --batch-size at least 1")
        if not 0.0 < self.learning_rate <= 1.0:  # a NaN fails this too
            raise InputError(f"--lr: must lie in (0, 1], got {self.learning_rate}")
        if not 0.05 < self.image_scale <= 1.0:
            raise InputError(f"--scale: must lie in (0.05, 1], got {self.image_scale}")
        if self.init_weights and not Path(self.init_weights).is_file():
            raise InputError(f"--init-weights: {self.init_weights}: no such file")


def _target(mask: np.ndarray):
    import torch

    rows, cols = np.nonzero(mask)
    box = [cols.min(), rows.min(), cols.max() + 1, rows.max() + 1]
    return {
        "boxes": torch.tensor([box], dtype=torch.float32),
        "labels": torch.tensor([1], dtype=torch.int64),
        "masks": torch.from_numpy(mask[None].astype(np.uint8)),
    }


def _epoch_losses(model, images, masks, order, batch_size, optimizer, weight) -> dict[str, float]:
    """Mean loss components over `order`; trains when given an optimizer, else only evaluates (the losses need
    train mode, so batch norm alone is switched to inference)."""
    import torch

    model.train()
    if optimizer is None:
        for module in model.modules():
            if isinstance(module, torch.nn.BatchNorm2d):
                module.eval()
    totals = dict.fromkeys(LOSS_NAMES, 0.0)
    for start in range(0, len(order), batch_size):
        batch = order[start : start + batch_size]
        inputs = [image_tensor(images[i]) for i in batch]
        targets = [_target(masks[i]) for i in batch]
        with torch.set_grad_enabled(optimizer is not None):
            losses = model(inputs, targets)
            total = sum(losses[k] * (weight if k == "loss_mask" else 1.0) for k in LOSS_NAMES)
            if optimizer is not None:
                optimizer.zero_grad()
                total.backward()
                # From random weights the first steps' gradients can be huge; clipping keeps SGD from diverging.
                torch.nn.utils.clip_grad_norm_(model.parameters(), GRADIENT_CLIP)
                optimizer.step()
        for k in LOSS_NAMES:
            totals[k] += losses[k].item() * len(batch)
    return {k: v / len(order) for k, v in totals.items()}


def train(config: TrainConfig, out: Path, progress: bool = True) -> list[dict]:
    """Train, log every loss component per epoch, keep best.pt (lowest validation loss) and last.pt in `out`."""
    import torch

    require_torchvision()  # a clear error before the renders when it is missing
    initial = read_state_dict(Path(config.init_weights), "--init-weights") if config.init_weights else None
    torch.manual_seed(config.seed)
    images, masks = render_training_set(config.n_images, config.seed, config.image_scale, progress)
    rng = np.random.default_rng(config.seed)
    order = rng.permutation(len(images))
    n_val = max(1, round(config.validation_fraction * len(images)))
    val, train_idx = order[:n_val], order[n_val:]
    model = build_model(config.backbone, images[0].shape[:2])
    if initial is not None:
        own = model.state_dict()
        fitting = {k: v for k, v in initial.items() if k in own and own[k].shape == v.shape}
        model.load_state_dict(fitting, strict=False)
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.SGD(
        params, lr=config.learning_rate, momentum=config.momentum, weight_decay=config.weight_decay
    )
    out.mkdir(parents=True, exist_ok=True)
    meta = {"train": asdict(config), "image_size": list(images[0].shape[:2]), "validation_images": val.tolist()}
    history, best, stale = [], float("inf"), 0
    for epoch in range(1, config.epochs + 1):
        shuffled = rng.permutation(train_idx)
        train_losses = _epoch_losses(
            model, images, masks, shuffled, config.batch_size, optimizer, config.mask_loss_weight
        )
        val_losses = _epoch_losses(model, images, masks, val, config.batch_size, None, config.mask_loss_weight)
        val_total = sum(val_losses[k] * (config.mask_loss_weight if k == "loss_mask" else 1.0) for k in LOSS_NAMES)
        row = {
            "epoch": epoch,
            **{f"train_{k}": v for k, v in train_losses.items()},
            **{f"val_{k}": v for k, v in val_losses.items()},
            "val_total": val_total,
        }
        history.append(row)
        if progress:
            print(f"epoch {epoch}: " + ", ".join(f"{k} {v:.4f}" for k, v in row.items() if k != "epoch"))
        _save(model, out / "last.pt", meta | {"epoch": epoch})
        if val_total < best:
            best, stale = val_total, 0
            _save(model, out / "best.pt", meta | {"epoch": epoch})
        else:
            stale += 1
        _write_history(out, history)
        if stale >= config.patience:
            break
    return history


def _save(model, path: Path, meta: dict) -> None:
    import torch

    atomic_write(path, lambda tmp: torch.save(model.state_dict(), tmp))
    atomic_write_json(path.with_suffix(".json"), meta)


def _write_history(out: Path, history: list[dict]) -> None:
    keys = list(history[0])
    lines = [",".join(keys)] + [",".join(f"{row[k]:.6g}" for k in keys) for row in history]
    atomic_write_text(out / "history.csv", "\n".join(lines) + "\n")
