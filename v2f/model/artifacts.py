"""Save and load a trained V2F model (proposed or paper) without executing code from the files.

No file of a model directory can run code when loaded: the Stage-3 networks are safetensors (tensors and a JSON
header, nothing else), the proposed model's linear stages and conformal residuals are plain JSON numbers, and the
paper model's Stage-1 boosters are skops files whose every type must be on an exact list (STAGE1_TYPES; a type not on
it, say builtins.exec, is refused before skops builds anything). metadata.json holds the kind, the feature order,
category levels, parameters, the training domain, the eps_y prior, the data hash, the library versions, a sha256 of
every file the loader reads and a manifest hash over all of it; it is checked against a schema
(`v2f.model.artifact_schema`) and the files it lists must be exactly the ones this kind of model reads, inside the
directory. A tampered, truncated or hand-edited directory is refused with one line naming the file. What integrity
does and does not protect against: docs/security.md.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np
import pandas as pd
import safetensors.torch
import sklearn
import skops.io as sio
import torch
from safetensors import SafetensorError
from sklearn.ensemble import GradientBoostingRegressor

from v2f import __version__
from v2f.errors import InputError
from v2f.io import atomic_write, atomic_write_json, read_sealed_dir, seal, sha256_file
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES
from v2f.model.artifact_schema import MODEL_FORMAT, MODEL_METADATA
from v2f.model.conformal import LogConformal
from v2f.model.domain import TrainingDomain
from v2f.model.features import FEATURE_NAMES
from v2f.model.in_hand import InHandBound
from v2f.model.proposed import LinearStage, V2FProposed
from v2f.model.v2f_model import ResidualNet, TrainingLog, V2FModel

_STAGE3 = "stage3.safetensors"
_STAGE1 = {"modulus_model_": "stage1_E.skops", "poisson_model_": "stage1_nu.skops"}
# Every type a fitted GradientBoostingRegressor's skops file names, exactly (no prefixes): anything else is refused.
STAGE1_TYPES = frozenset(
    {
        "builtins.dict",
        "builtins.list",
        "builtins.str",
        "builtins.tuple",
        "numpy.float64",
        "numpy.ndarray",
        "numpy.random.mtrand.RandomState",
        "sklearn._loss._loss.CyHalfSquaredError",
        "sklearn._loss.link.IdentityLink",
        "sklearn._loss.link.Interval",
        "sklearn._loss.loss.HalfSquaredError",
        "sklearn.dummy.DummyRegressor",
        "sklearn.ensemble._gb.GradientBoostingRegressor",
        "sklearn.tree._classes.DecisionTreeRegressor",
        "sklearn.tree._tree.Tree",
    }
)


def _member(i: int) -> str:
    return f"stage3_member{i}.safetensors"


def expected_files(metadata: dict) -> set[str]:
    """The files the loader reads for this metadata: exactly these must be listed."""
    if metadata["kind"] == "proposed":
        return {_STAGE3} if metadata["alpha"] < 1.0 else set()
    return set(_STAGE1.values()) | {_member(i) for i in range(metadata["params"]["n_members"])}


def _write(directory: Path, name: str, write, files: dict[str, str]) -> None:
    atomic_write(directory / name, write)
    files[name] = sha256_file(directory / name)


def _save_net(net: torch.nn.Module):
    return lambda tmp: safetensors.torch.save_file(net.state_dict(), str(tmp))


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
            _write(directory, _STAGE3, _save_net(model.residual_net_), files)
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
            "conformal_prior_eps_residuals": model.conformal_prior_eps_.residuals.tolist(),
            "conformal_stiffness_errors": model.stiffness_errors_.tolist(),
            "stiffness_log_sd": model.stiffness_log_sd_,
            "stiffness_slope": model.stiffness_slope_,
        }
    else:
        for attribute, name in _STAGE1.items():
            _write(directory, name, lambda tmp, a=attribute: sio.dump(getattr(model, a), tmp), files)
        for i, net in enumerate(model.members_):
            _write(directory, _member(i), _save_net(net), files)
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
        "format": MODEL_FORMAT,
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
    metadata = seal(json.loads(json.dumps(metadata)))  # as load_model will read it back: lists, not tuples
    MODEL_METADATA.validate(metadata, "metadata")  # never write what load_model would refuse
    atomic_write_json(directory / "metadata.json", metadata)


def _skops_version() -> str:
    import skops

    return skops.__version__


def load_model(directory: Path) -> tuple[V2FModel | V2FProposed, dict]:
    """The model in `directory`, after its metadata, manifest and every file's checksum are verified."""
    directory = Path(directory)
    metadata = read_metadata(directory)
    try:
        model = (
            _load_proposed(directory, metadata) if metadata["kind"] == "proposed" else _load_paper(directory, metadata)
        )
        model.domain_ = TrainingDomain.from_json(metadata["domain"])
        model.eps_y_prior_ = metadata["eps_y_prior"]
        _probe(model)
    except (ValueError, RuntimeError, KeyError, IndexError) as exc:  # shapes that do not fit each other
        raise InputError(f"{directory / 'metadata.json'}: inconsistent model ({str(exc).splitlines()[0]})") from None
    return model, metadata


def read_metadata(directory: Path) -> dict:
    """metadata.json checked against its schema and manifest, and its files against their checksums."""
    metadata = read_sealed_dir(
        directory,
        "model",
        MODEL_FORMAT,
        "train one with `v2f train` (or delete the directory)",
        expected_files,
        _check_model_metadata,
    )
    if metadata["kind"] == "paper" and len(metadata["training"]) != metadata["params"]["n_members"]:
        raise InputError(f"{directory / 'metadata.json'}: training: expected one log per member")
    return metadata


def _check_model_metadata(metadata: dict, meta_path: Path) -> None:
    MODEL_METADATA.validate(metadata, str(meta_path))


def _probe(model: V2FModel | V2FProposed) -> None:
    """One prediction at the training domain's lower corner: the stored arrays must fit each other."""
    cultivar, hydration = model.domain_.groups[0].split("/")
    row = {"date_type": cultivar, "hydration_state": hydration, **model.domain_.minimum}
    for eps_y_from_prior in (False, True):  # both calibration sets
        detail = model.predict_details(pd.DataFrame([row]), source="model probe", eps_y_from_prior=eps_y_from_prior)
        if not np.isfinite(detail.select_dtypes("number").to_numpy()).all():
            raise ValueError("a probe prediction is not finite")


# A value a trained model of ours holds stays far inside these: weights within 1e4, standardised log features with
# scales in (1e-6, 1e3]. A resealed manifest proves the files match each other, not that their numbers are sane.
MAX_WEIGHT = 1e4


def _values(name: str, values, low: float, high: float) -> np.ndarray:
    """`values` as a float array, every entry finite and in [low, high]; else ValueError naming it."""
    array = np.asarray(values, dtype=float)
    if not (np.isfinite(array).all() and (array >= low).all() and (array <= high).all()):
        raise ValueError(f"{name}: values outside [{low:g}, {high:g}] or not finite")
    return array


def _load_net(net: torch.nn.Module, path: Path) -> torch.nn.Module:
    try:
        state = safetensors.torch.load_file(str(path))
    except (SafetensorError, OSError) as exc:
        raise InputError(f"{path}: not a safetensors file ({exc})") from None
    for key, tensor in state.items():
        if tensor.dtype != torch.float32:
            raise InputError(f"{path}: {key} holds {tensor.dtype}, expected float32 weights")
        if not (torch.isfinite(tensor).all() and tensor.abs().max() <= MAX_WEIGHT):
            raise InputError(f"{path}: {key} holds weights that are not finite or beyond {MAX_WEIGHT:g}")
    try:
        net.load_state_dict(state)
    except RuntimeError:
        raise InputError(f"{path}: weights do not fit the network in metadata.json") from None
    net.eval()
    return net


def _stage(data: dict) -> LinearStage:
    return LinearStage(
        float(_values("intercept", data["intercept"], -1e6, 1e6)), _values("weights", data["weights"], -1e6, 1e6)
    )


def _load_proposed(directory: Path, metadata: dict) -> V2FProposed:
    params = dict(metadata["params"])
    params["capacities"] = tuple(tuple(c) for c in params["capacities"])
    params["stage2_penalties"] = tuple(params["stage2_penalties"])
    params["interaction_penalties"] = tuple(params["interaction_penalties"])
    model = V2FProposed(**params)
    model.log_mean_ = _values("log_mean", metadata["log_mean"], -1e3, 1e3)
    model.log_scale_ = _values("log_scale", metadata["log_scale"], 1e-6, 1e3)
    model.modulus_, model.poisson_ = _stage(metadata["modulus"]), _stage(metadata["poisson"])
    model.hertz_ = _stage(metadata["hertz"])
    model.penalties_, model.alpha_ = tuple(metadata["penalties"]), float(metadata["alpha"])
    model.hidden_ = tuple(metadata["hidden"])
    model.selection_ = metadata["selection"]
    groups = np.array(metadata["conformal_groups"])
    prior_residuals = np.array(metadata["conformal_prior_eps_residuals"])
    stiffness_errors = np.array(metadata["conformal_stiffness_errors"])
    for name, values in (
        ("conformal_prior_eps_residuals", prior_residuals),
        ("conformal_stiffness_errors", stiffness_errors),
    ):
        if len(values) != len(groups):
            raise ValueError(f"{name}: expected one per conformal group")
    model.conformal_ = LogConformal.fit(np.array(metadata["conformal_residuals"]), groups)
    model.conformal_prior_eps_ = LogConformal.fit(prior_residuals, groups)
    model.stiffness_errors_ = stiffness_errors
    model.in_hand_ = InHandBound.fit(prior_residuals, stiffness_errors, groups)
    model.stiffness_log_sd_ = float(_values("stiffness_log_sd", metadata["stiffness_log_sd"], 0.0, 10.0))
    model.stiffness_slope_ = float(_values("stiffness_slope", metadata["stiffness_slope"], -1e3, 1e3))
    model.residual_net_ = None
    if model.alpha_ < 1.0:
        net = ResidualNet(len(model.log_mean_), model.hidden_)
        model.residual_net_ = _load_net(net, directory / _STAGE3)
    return model


def _load_skops(path: Path):
    try:
        untrusted = sio.get_untrusted_types(file=path)
    except Exception as exc:  # skops raises whatever its zip and JSON readers raise on a damaged file
        raise InputError(f"{path}: not a skops file ({type(exc).__name__})") from None
    foreign = sorted(set(untrusted) - STAGE1_TYPES)
    if foreign:
        raise InputError(f"{path}: refuses to load untrusted type(s) {', '.join(foreign)}")
    try:
        booster = sio.load(path, trusted=list(untrusted))
    except Exception as exc:  # a schema that names only allowed types can still be malformed
        raise InputError(f"{path}: not a valid Stage-1 model ({type(exc).__name__})") from None
    if not isinstance(booster, GradientBoostingRegressor):  # allowed types can build a dict as well
        raise InputError(f"{path}: holds a {type(booster).__name__}, not a Stage-1 gradient-boosting model")
    return booster


def _load_paper(directory: Path, metadata: dict) -> V2FModel:
    params = dict(metadata["params"])
    params["hidden"] = tuple(params["hidden"])
    model = V2FModel(**params)
    for attribute, name in _STAGE1.items():
        setattr(model, attribute, _load_skops(directory / name))
    model.x_mean_ = _values("scaler mean", metadata["scaler"]["mean"], -1e6, 1e6)
    model.x_scale_ = _values("scaler scale", metadata["scaler"]["scale"], 1e-9, 1e6)
    model.residual_scale_ = float(_values("residual_scale_kPa", metadata["residual_scale_kPa"], 1e-9, 1e6))
    model.hertz_scale_ = float(_values("hertz_scale", metadata["hertz_scale"], 1e-9, 1e6))
    model.aleatoric_relative_ = float(metadata["aleatoric_relative"])
    model.logs_ = [TrainingLog(**log) for log in metadata["training"]]
    model.members_ = [
        _load_net(ResidualNet(len(FEATURE_NAMES), params["hidden"]), directory / _member(i))
        for i in range(params["n_members"])
    ]
    return model
