"""Reading the vision inputs, with one-line errors that name the file and what is wrong."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from v2f.errors import InputError
from v2f.vision.measure import Intrinsics


def read_rgb(path: Path) -> np.ndarray:
    import cv2

    if not Path(path).is_file():
        raise InputError(f"{path}: no such image")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(f"{path}: not a readable image")
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise InputError(f"{path}: expected a colour image, got shape {image.shape}")
    if image.dtype != np.uint8:
        raise InputError(f"{path}: expected 8 bits per channel, got {image.dtype}")
    return np.ascontiguousarray(image[:, :, 2::-1])


def read_depth(path: Path) -> np.ndarray:
    try:
        depth = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputError(f"{path}: no such depth file") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a NumPy depth array ({exc})") from None
    if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
        raise InputError(f"{path}: expected a 2-D float array of metres, got shape {depth.shape} {depth.dtype}")
    return depth.astype(np.float32)


def read_intrinsics(path: Path) -> Intrinsics:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such intrinsics file") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object")
    return Intrinsics.from_json(data, str(path))
