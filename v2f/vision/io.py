"""Reading the vision inputs, with one-line errors that name the file and what is wrong."""

from __future__ import annotations

import math
import numbers
from pathlib import Path

import cv2
import numpy as np

from v2f.errors import InputError
from v2f.io import quiet_stderr, read_json
from v2f.robot.camera import Intrinsics


def read_rgb(path: Path) -> np.ndarray:
    if not Path(path).is_file():
        raise InputError(f"{path}: no such image")
    with quiet_stderr():  # libpng's own warnings; a file it cannot read gets our one line below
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
    return Intrinsics.from_json(read_json(path, "intrinsics"), str(path))


def parse_measurement(data: dict, source: str = "measurement") -> dict[str, float]:
    """Y0_cm, Z0_cm, A0_cm2 (and V0_cm3 when given) of a `v2f vision measure` result: positive finite numbers."""
    measured = {}
    for key in ("Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3"):
        if key not in data:
            if key == "V0_cm3":
                continue
            raise InputError(f"{source}: missing {key}")
        value = data[key]
        # JSON true is a Python int: it must not pass as a 1 cm fruit. JSON integers are unbounded: past int64 numpy
        # cannot take them, past 1e308 not even a float.
        try:
            number = float(value) if isinstance(value, numbers.Real) and not isinstance(value, bool) else math.nan
        except OverflowError:
            number = math.inf
        if not (math.isfinite(number) and number > 0):
            shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:37] + "..."
            raise InputError(f"{source}: {key} must be a positive finite number, got {shown}")
        measured[key] = number
    return measured


def read_measurement(path: Path) -> dict[str, float]:
    return parse_measurement(read_json(path, "measurement"), str(path))
