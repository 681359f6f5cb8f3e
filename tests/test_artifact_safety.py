"""Issue #16, defects 1 and 3: a crafted model directory never runs code, and a tampered one is refused by name.

Each attack is made by someone who can write every file: the checksums and the manifest are rewritten to match
(`seal`), so what refuses it is the format itself (safetensors, skops's exact type list, the metadata schema).
"""

from __future__ import annotations

import hashlib
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import skops.io as sio
import torch

from v2f.errors import InputError
from v2f.io import seal
from v2f.lab.dataset import make_dataset
from v2f.model.artifacts import load_model, save_model
from v2f.model.proposed import V2FProposed
from v2f.model.v2f_model import V2FModel


@pytest.fixture(scope="module")
def frame():
    return make_dataset(120, 0, progress=False)


@pytest.fixture(scope="module")
def paper_dir(frame, tmp_path_factory):
    directory = tmp_path_factory.mktemp("paper") / "model"
    save_model(V2FModel(seed=0, n_members=1, epochs=50, patience=10).fit(frame), directory, {})
    return directory


@pytest.fixture(scope="module")
def proposed(frame, tmp_path_factory):
    """V2F (proposed) with a Stage-3 network, so that its weights file is written and read."""
    model = V2FProposed(seed=0, epochs=30, capacities=((4,),)).fit(frame)
    if model.residual_net_ is None:  # Stage 3 fell back: give it one, the artifact must round-trip it all the same
        model.hidden_, model.alpha_ = (4,), 0.5
        model.residual_net_ = model._train_mlp(model._design(frame, "t").logs, np.zeros(len(frame)), (4,), 0)
    directory = tmp_path_factory.mktemp("proposed") / "model"
    save_model(model, directory, {})
    return model, directory


class _Exec:
    def __init__(self, code: str):
        self.code = code

    def __reduce__(self):
        return (exec, (self.code,))


def _copy(directory: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(directory, tmp_path / "copy"))


def _rewrite(directory: Path, edit=None, reseal: bool = True) -> None:
    """Edit metadata.json, recompute every listed file's checksum and (by default) the manifest, as an attacker can."""
    meta = json.loads((directory / "metadata.json").read_text())
    if edit is not None:
        edit(meta)
    for name in meta["files"]:
        if (directory / name).is_file():
            meta["files"][name] = hashlib.sha256((directory / name).read_bytes()).hexdigest()
    (directory / "metadata.json").write_text(json.dumps(seal(meta) if reseal else meta))


def _refused(directory: Path, names: str, marker: Path | None = None) -> str:
    with pytest.raises(InputError) as info:
        load_model(directory)
    message = str(info.value)
    assert "\n" not in message and names in message, message
    assert marker is None or not marker.exists(), "the crafted artifact ran code"
    return message


def test_both_kinds_round_trip_exactly(frame, paper_dir, proposed):
    model, directory = proposed
    loaded, metadata = load_model(directory)
    np.testing.assert_array_equal(loaded.predict_details(frame).to_numpy(), model.predict_details(frame).to_numpy())
    assert set(metadata["files"]) == {"stage3.safetensors"}
    _, metadata = load_model(paper_dir)
    assert set(metadata["files"]) == {"stage1_E.skops", "stage1_nu.skops", "stage3_member0.safetensors"}
    assert not list(paper_dir.glob("*.pt")) and not list(directory.glob("*.pt"))  # no pickle is ever written


def test_skops_calling_builtins_exec_is_refused_without_running(paper_dir, tmp_path):
    copy, marker = _copy(paper_dir, tmp_path), tmp_path / "ran"
    target = copy / "stage1_E.skops"
    with zipfile.ZipFile(target) as z:
        schema = json.loads(z.read("schema.json"))
    payload = {"__class__": "str", "__module__": "builtins", "__loader__": "JsonNode", "is_json": True}
    payload["content"] = json.dumps(f"open({str(marker)!r}, 'w')")
    schema.update(
        __class__="exec",
        __module__="builtins",
        __loader__="ConstructorFromReduceNode",
        content={"__class__": "tuple", "__module__": "builtins", "__loader__": "TupleNode", "content": [payload]},
    )
    with zipfile.ZipFile(target, "w") as z:
        z.writestr("schema.json", json.dumps(schema))
    _rewrite(copy)
    message = _refused(copy, "stage1_E.skops", marker)
    assert "builtins.exec" in message


@pytest.mark.parametrize("kind", ["paper", "proposed"])
def test_a_pickle_in_place_of_the_weights_is_refused_without_running(kind, paper_dir, proposed, tmp_path):
    copy, marker = _copy(paper_dir if kind == "paper" else proposed[1], tmp_path), tmp_path / "ran"
    name = "stage3_member0.safetensors" if kind == "paper" else "stage3.safetensors"
    (copy / name).write_bytes(pickle.dumps(_Exec(f"open({str(marker)!r}, 'w')")))
    _rewrite(copy)
    _refused(copy, name, marker)


def test_an_edited_metadata_field_breaks_the_manifest(paper_dir, proposed, tmp_path):
    copy = _copy(paper_dir, tmp_path)
    _rewrite(copy, lambda m: m.update(hertz_scale=m["hertz_scale"] * 40), reseal=False)
    assert "manifest mismatch" in _refused(copy, "metadata.json")
    shutil.rmtree(copy)
    copy = _copy(proposed[1], tmp_path)
    edit = lambda m: m.update(conformal_residuals=[r + 3 for r in m["conformal_residuals"]])  # noqa: E731
    _rewrite(copy, edit, reseal=False)
    assert "manifest mismatch" in _refused(copy, "metadata.json")


@pytest.mark.parametrize(
    ("edit", "says"),
    [
        (lambda m: m.update(hertz_scale=1e6), "hertz_scale"),
        (lambda m: m.update(hertz_scale="0.2"), "hertz_scale"),
        (lambda m: m["scaler"].update(scale=[0.0] * 9), "scale"),
        (lambda m: m.pop("scaler"), "missing scaler"),
        (lambda m: m.update(extra_code="import os"), "unknown extra_code"),
        (lambda m: m.update(files={}), "files must list exactly"),
        (lambda m: m["files"].update({"../data.csv": "0" * 64}), "files must list exactly"),
        (lambda m: m["files"].update({"/etc/passwd": "0" * 64}), "files must list exactly"),
        (lambda m: m["params"].update(n_members=3), "files must list exactly"),
        (lambda m: m["domain"].update(groups=["Medjool/Normal"]), "groups"),
        (lambda m: m["eps_y_prior"].update(all=-1), "eps_y_prior"),
    ],
)
def test_a_resealed_metadata_outside_its_schema_is_refused(paper_dir, tmp_path, edit, says):
    copy = _copy(paper_dir, tmp_path)
    _rewrite(copy, edit)
    assert says in _refused(copy, "metadata.json")


@pytest.mark.parametrize("key", ["conformal_prior_eps_residuals", "conformal_stiffness_errors"])
@pytest.mark.parametrize(
    "edit",
    [
        lambda m, key: m.update({key: m[key][:-1]}),
        lambda m, key: m.update({key: ["0.1"] * len(m["conformal_groups"])}),
        lambda m, key: m.pop(key),
    ],
)
def test_a_resealed_prior_calibration_that_does_not_fit_is_refused(proposed, tmp_path, edit, key):
    copy = _copy(proposed[1], tmp_path)
    _rewrite(copy, lambda m: edit(m, key))
    assert key in _refused(copy, "metadata.json")


@pytest.mark.parametrize("value", [0.0, -0.1, 50.0, "0.1", None])
def test_a_resealed_stiffness_spread_outside_its_range_is_refused(proposed, tmp_path, value):
    copy = _copy(proposed[1], tmp_path)
    _rewrite(copy, lambda m: m.update(stiffness_log_sd=value))
    assert "stiffness_log_sd" in _refused(copy, "metadata.json")


@pytest.mark.parametrize("value", [-50.0, "1", None])
def test_a_resealed_stiffness_slope_outside_its_range_is_refused(proposed, tmp_path, value):
    copy = _copy(proposed[1], tmp_path)
    _rewrite(copy, lambda m: m.update(stiffness_slope=value))
    assert "stiffness_slope" in _refused(copy, "metadata.json")


def test_a_listed_file_linked_outside_the_directory_is_refused(paper_dir, tmp_path):
    copy = _copy(paper_dir, tmp_path)
    outside = tmp_path / "elsewhere.skops"
    shutil.move(copy / "stage1_nu.skops", outside)
    (copy / "stage1_nu.skops").symlink_to(outside)
    assert "outside the model directory" in _refused(copy, "stage1_nu.skops")


@pytest.mark.parametrize(
    ("text", "says"), [("[]", "expected a JSON object"), ("{not json", "not valid JSON"), (b"\xff\xfe", "not UTF-8")]
)
def test_a_metadata_json_that_is_not_an_object_is_refused(paper_dir, tmp_path, text, says):
    copy = _copy(paper_dir, tmp_path)
    (copy / "metadata.json").write_bytes(text.encode() if isinstance(text, str) else text)
    assert says in _refused(copy, "metadata.json")


def test_a_truncated_weights_file_is_refused(paper_dir, tmp_path):
    copy = _copy(paper_dir, tmp_path)
    path = copy / "stage3_member0.safetensors"
    path.write_bytes(path.read_bytes()[:100])
    assert "checksum mismatch" in _refused(copy, "stage3_member0.safetensors")
    _rewrite(copy)
    _refused(copy, "stage3_member0.safetensors")


def test_resealed_integer_weights_are_refused(paper_dir, tmp_path):
    import safetensors.torch

    copy = _copy(paper_dir, tmp_path)
    path = copy / "stage3_member0.safetensors"
    state = safetensors.torch.load_file(str(path))
    safetensors.torch.save_file({k: v.round().to(torch.int32) for k, v in state.items()}, str(path))
    _rewrite(copy)
    assert "expected float32 weights" in _refused(copy, "stage3_member0.safetensors")


@pytest.mark.parametrize("value", [1e300, 0.0, -1.0])
def test_a_resealed_absurd_log_scale_is_refused(proposed, tmp_path, value):
    copy = _copy(proposed[1], tmp_path)
    _rewrite(copy, lambda m: m.update(log_scale=[value] * len(m["log_scale"])))
    assert "log_scale" in _refused(copy, "metadata.json")


def test_a_skops_file_that_unpacks_to_a_dict_is_refused(paper_dir, tmp_path):
    copy = _copy(paper_dir, tmp_path)
    sio.dump({"n_estimators": 3}, copy / "stage1_E.skops")
    _rewrite(copy)
    assert "holds a dict" in _refused(copy, "stage1_E.skops")
