"""Save and load a trained V2F model (proposed or paper) without executing code from the files.

torch weights are loaded with weights_only=True; the paper model's Stage-1 boosters are skops files loaded against an
allow-list of sklearn types; the proposed model's linear stages and conformal residuals are plain JSON numbers.
metadata.json holds the kind, the feature order, category levels, parameters, the training domain, the eps_y prior,
the data hash, the library versions and a sha256 of every file, so a tampered or truncated artifact is refused.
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
from v2f.model.conformal import LogConformal
from v2f.model.domain import TrainingDomain
from v2f.model.features import FEATURE_NAMES
from v2f.model.proposed import LinearStage, ResidualMLP, V2FProposed
from v2f.model.v2f_model import ResidualNet, TrainingLog, V2FModel

FORMAT = "v2f-model/2"
_STAGE3 = "stage3.pt"
_STAGE1 = {"modulus_model_": "stage1_E.skops", "poisson_model_": "stage1_nu.skops"}
_TRUSTED_PREFIXES = ("sklearn.", "numpy.", "builtins.", "collections.", "scipy.")


def sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _write(directory: Path, name: str, write, files: dict[str, str]) -> None:
    atomic_write(directory / name, write)
    files[name] = sha256_file(directory / name)


def _linear(stage: LinearStage) -> dict:
    return {"intercept": stage.intercept, "weights": stage.weights.tolist()}


def save_model(model: V2FModel | V2FProposed, directory: Path, extra: dict) -> None:
    """Write the model's files and metadata.json (with `extra`, e.g. the data's path and hash)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    params = model.get_params()
    if isinstance(model, V2FProposed):
        if model.residual_net_ is not None:
            _write(directory, _STAGE3, lambda tmp: torch.save(model.residual_net_.state_dict(), tmp), files)
        params["capacities"] = [list(c) for c in model.capacities]
        params["stage2_penalties"] = list(model.stage2_penalties)
        params["interaction_penalties"] = list(model.interaction_penalties)
        state = {
            "kind": "proposed",
            "log_mean": model.log_mean_.tolist(),
            "log_scale": model.log_scale_.tolist(),
            "modulus": _linear(model.modulus_),
            "poisson": _linear(model.poisson_),
            "hertz": _linear(model.hertz_),
            "penalties": list(model.penalties_),
            "hidden": list(model.hidden_),
            "alpha": model.alpha_,
            "selection": model.selection_,
            "conformal_residuals": model.conformal_.residuals.tolist(),
            "conformal_groups": model.conformal_.groups.tolist(),
        }
    else:
        for attribute, name in _STAGE1.items():
            _write(directory, name, lambda tmp, a=attribute: sio.dump(getattr(model, a), tmp), files)
        for i, net in enumerate(model.members_):
            _write(directory, f"stage3_member{i}.pt", lambda tmp, net=net: torch.save(net.state_dict(), tmp), files)
        params["hidden"] = list(model.hidden)
        state = {
            "kind": "paper",
            "dropped_reference": {"date_type": "Ajwa", "hydration_state": "Dried"},
            "scaler": {"mean": model.x_mean_.tolist(), "scale": model.x_scale_.tolist()},
            "residual_scale_kPa": model.residual_scale_,
            "hertz_scale": model.hertz_scale_,
            "aleatoric_relative": model.aleatoric_relative_,
            "training": [vars(log) for log in model.logs_],
        }
    metadata = {
        "format": FORMAT,
        "feature_order": list(FEATURE_NAMES),
        "category_levels": {"date_type": list(CULTIVARS), "hydration_state": list(HYDRATION_STATES)},
        "params": params,
        **state,
        "domain": model.domain_.to_json(),
        "eps_y_prior": model.eps_y_prior_,
        "versions": {
            "v2f": __version__,
            "torch": torch.__version__,
            "sklearn": sklearn.__version__,
            "numpy": np.__version__,
            "skops": _skops_version(),
            "python": platform.python_version(),
        },
        "files": files,
        **extra,
    }
    atomic_write_json(directory / "metadata.json", metadata)


def _skops_version() -> str:
    import skops

    return skops.__version__


def load_model(directory: Path) -> tuple[V2FModel | V2FProposed, dict]:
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
    model = _load_proposed(directory, metadata) if metadata["kind"] == "proposed" else _load_paper(directory, metadata)
    model.domain_ = TrainingDomain.from_json(metadata["domain"])
    model.eps_y_prior_ = metadata["eps_y_prior"]
    return model, metadata


def _stage(data: dict) -> LinearStage:
    return LinearStage(float(data["intercept"]), np.array(data["weights"], float))


def _load_proposed(directory: Path, metadata: dict) -> V2FProposed:
    params = dict(metadata["params"])
    params["capacities"] = tuple(tuple(c) for c in params["capacities"])
    params["stage2_penalties"] = tuple(params["stage2_penalties"])
    params["interaction_penalties"] = tuple(params["interaction_penalties"])
    model = V2FProposed(**params)
    model.log_mean_, model.log_scale_ = np.array(metadata["log_mean"]), np.array(metadata["log_scale"])
    model.modulus_, model.poisson_ = _stage(metadata["modulus"]), _stage(metadata["poisson"])
    model.hertz_ = _stage(metadata["hertz"])
    model.penalties_, model.alpha_ = tuple(metadata["penalties"]), float(metadata["alpha"])
    model.hidden_ = tuple(metadata["hidden"])
    model.selection_ = metadata["selection"]
    model.conformal_ = LogConformal.fit(
        np.array(metadata["conformal_residuals"]), np.array(metadata["conformal_groups"])
    )
    model.residual_net_ = None
    if model.alpha_ < 1.0:
        net = ResidualMLP(len(model.log_mean_), model.hidden_)
        net.load_state_dict(torch.load(directory / _STAGE3, weights_only=True))
        net.eval()
        model.residual_net_ = net
    return model


def _load_paper(directory: Path, metadata: dict) -> V2FModel:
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
    return model
