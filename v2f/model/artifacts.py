"""Save and load a trained V2FModel without executing code from the files.

torch weights are loaded with weights_only=True; the Stage-1 boosters are skops files loaded against an allow-list
of sklearn types; metadata.json holds the feature order, category levels, scaler, alpha, seed, the data hash, the
library versions and a sha256 of every file, so a tampered or truncated artifact is refused.
"""

from __future__ import annotations

import hashlib
import json
import platform
from pathlib import Path

import numpy as np
import sklearn
import skops.io as sio
import torch

from v2f import __version__
from v2f.errors import InputError
from v2f.io import atomic_write, atomic_write_json
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES
from v2f.model.features import FEATURE_NAMES
from v2f.model.v2f_model import ResidualNet, TrainingLog, V2FModel

FORMAT = "v2f-model/1"
_STAGE1 = {"modulus_model_": "stage1_E.skops", "poisson_model_": "stage1_nu.skops"}
_TRUSTED_PREFIXES = ("sklearn.", "numpy.", "builtins.", "collections.", "scipy.")


def sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def save_model(model: V2FModel, directory: Path, extra: dict) -> None:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    files = {}
    for attribute, name in _STAGE1.items():
        atomic_write(directory / name, lambda tmp, a=attribute: sio.dump(getattr(model, a), tmp))
        files[name] = sha256_file(directory / name)
    for i, net in enumerate(model.members_):
        name = f"stage3_member{i}.pt"
        atomic_write(directory / name, lambda tmp, net=net: torch.save(net.state_dict(), tmp))
        files[name] = sha256_file(directory / name)
    metadata = {
        "format": FORMAT,
        "feature_order": list(FEATURE_NAMES),
        "category_levels": {"date_type": list(CULTIVARS), "hydration_state": list(HYDRATION_STATES)},
        "dropped_reference": {"date_type": "Ajwa", "hydration_state": "Dried"},
        "params": model.get_params(),
        "scaler": {"mean": model.x_mean_.tolist(), "scale": model.x_scale_.tolist()},
        "residual_scale_kPa": model.residual_scale_,
        "hertz_scale": model.hertz_scale_,
        "aleatoric_relative": model.aleatoric_relative_,
        "training": [vars(log) for log in model.logs_],
        "versions": {"v2f": __version__, "torch": torch.__version__, "sklearn": sklearn.__version__,
                     "numpy": np.__version__, "skops": _skops_version(), "python": platform.python_version()},
        "files": files,
        **extra,
    }  # fmt: skip
    metadata["params"]["hidden"] = list(model.hidden)
    atomic_write_json(directory / "metadata.json", metadata)


def _skops_version() -> str:
    import skops

    return skops.__version__


def load_model(directory: Path) -> tuple[V2FModel, dict]:
    directory = Path(directory)
    meta_path = directory / "metadata.json"
    if not meta_path.is_file():
        raise InputError(f"{directory}: not a model directory (no metadata.json); train one with `v2f train`")
    try:
        metadata = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{meta_path}: corrupt metadata ({exc.msg})") from None
    if metadata.get("format") != FORMAT:
        raise InputError(f"{meta_path}: unknown model format {metadata.get('format')!r} (expected {FORMAT})")
    if metadata.get("feature_order") != list(FEATURE_NAMES):
        raise InputError(f"{meta_path}: feature order differs from this version of v2f")
    for name, digest in metadata["files"].items():
        path = directory / name
        if not path.is_file():
            raise InputError(f"{path}: missing model file")
        if sha256_file(path) != digest:
            raise InputError(f"{path}: checksum mismatch, the file was changed or truncated")
    params = dict(metadata["params"])
    params["hidden"] = tuple(params["hidden"])
    model = V2FModel(**params)
    for attribute, name in _STAGE1.items():
        path = directory / name
        untrusted = sio.get_untrusted_types(file=path)
        foreign = [t for t in untrusted if not t.startswith(_TRUSTED_PREFIXES)]
        if foreign:
            raise InputError(f"{path}: refuses to load untrusted type(s) {', '.join(foreign)}")
        setattr(model, attribute, sio.load(path, trusted=untrusted))
    model.x_mean_ = np.array(metadata["scaler"]["mean"])
    model.x_scale_ = np.array(metadata["scaler"]["scale"])
    model.residual_scale_ = float(metadata["residual_scale_kPa"])
    model.hertz_scale_ = float(metadata["hertz_scale"])
    model.aleatoric_relative_ = float(metadata["aleatoric_relative"])
    model.logs_ = [TrainingLog(**log) for log in metadata["training"]]
    model.members_ = []
    for i in range(params["n_members"]):
        net = ResidualNet(len(FEATURE_NAMES), params["hidden"])
        state = torch.load(directory / f"stage3_member{i}.pt", weights_only=True)
        net.load_state_dict(state)
        net.eval()
        model.members_.append(net)
    return model, metadata
