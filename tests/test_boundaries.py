"""Issue #16, defects 2, 5 and 6: the envelope's settings are validated once at every boundary (exit 3), a command's
run directory is staged and arrives whole or not at all, --out is checked before the work, and the CLI's errors are
one line."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from v2f.cli import main
from v2f.config import build_config
from v2f.errors import InputError, Refusal
from v2f.io import atomic_write_json, atomic_write_text, check_out, json_text, staged_dir
from v2f.lab.dataset import make_dataset
from v2f.model.eps_prior import with_prior_eps_y
from v2f.model.setpoint import GraspEnvelopeConfig, compute_setpoint, envelope_problem

UNSAFE = [
    {"safety_factor": 5.0},
    {"safety_factor": -1.0},
    {"safety_factor": 0.0},
    {"friction_coefficient": -1.0},
    {"friction_coefficient": 50.0},
    {"density_g_cm3": -1.0},
    {"max_acceleration_m_s2": 0.0},
    {"slip_margin_required": 0.5},
    {"lower_bound_percentile": 0.0},
    {"lower_bound_percentile": 60.0},  # above the median: more likely than not above the truth
    {"lower_bound_percentile": 150.0},  # not a percentile at all
]


@pytest.mark.parametrize("change", UNSAFE)
def test_unsafe_envelope_settings_are_refused_by_name(change):
    (name,) = change
    with pytest.raises(Refusal, match=name):
        GraspEnvelopeConfig(**change)


def test_the_defaults_and_the_limits_themselves_are_accepted():
    assert envelope_problem(GraspEnvelopeConfig()) is None
    assert envelope_problem(GraspEnvelopeConfig(safety_factor=1.0, friction_coefficient=1.5)) is None
    assert envelope_problem(GraspEnvelopeConfig(lower_bound_percentile=50.0)) is None


def test_a_higher_lower_bound_percentile_accepts_more_risk(small_model):
    """The bound at percentile p of the calibrated predictive distribution: a fresh fruit lies below it about p % of
    the time, and a higher p gives a higher bound and set-point."""
    model, metadata = small_model
    fresh = make_dataset(400, 515151, progress=False)
    camera = with_prior_eps_y(fresh, metadata["eps_y_prior"])
    truth = fresh["stress_y_kPa"].to_numpy()
    below = {}
    for p in (5.0, 20.0, 50.0):
        bound = model.predict_details(camera, eps_y_from_prior=True, lower_percentile=p)["sigma_lower_bound_kPa"]
        below[p] = float(np.mean(truth < bound.to_numpy()))
    assert below[5.0] < 0.1 and 0.1 < below[20.0] < 0.3 and 0.35 < below[50.0] < 0.65
    row = camera.iloc[0][["date_type", "hydration_state", "Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3", "eps_y"]].to_dict()
    forces = [
        compute_setpoint(model, row, GraspEnvelopeConfig(lower_bound_percentile=p), eps_y_from_prior=True).F_set_N
        for p in (5.0, 20.0, 50.0)
    ]
    assert forces[0] < forces[1] < forces[2]


@pytest.mark.parametrize("change", UNSAFE[:1] + UNSAFE[3:4] + UNSAFE[5:6] + UNSAFE[-2:])
def test_no_unsafe_envelope_can_be_made_so_none_reaches_a_set_point(change):
    """Validation lives in construction: `replace` and the TOML/--set path meet the same check."""
    with pytest.raises(Refusal, match=next(iter(change))):
        dataclasses.replace(GraspEnvelopeConfig(), **change)
    with pytest.raises(Refusal, match=rf"^x\.toml: unsafe envelope: {next(iter(change))}"):
        build_config(GraspEnvelopeConfig, change, None, "x.toml")


def test_predict_run_and_campaign_refuse_with_status_3(small_model_dir, tmp_path, capsys):
    fruit = ["--cultivar", "Ajwa", "--hydration", "Normal", "--y0", "2.5", "--z0", "3.5", "--a0", "7"]
    assert main(["predict", "--model", str(small_model_dir), *fruit, "--set", "safety_factor=5"]) == 3
    out = tmp_path / "run"
    assert main(["run", "--model", str(small_model_dir), "--out", str(out), "--set", "envelope.safety_factor=-1"]) == 3
    assert not out.exists()
    toml = tmp_path / "c.toml"
    toml.write_text('[campaign]\ncultivars = ["Ajwa"]\nhydrations = ["Normal"]\nsafety_factors = [5.0]\n')
    assert main(["campaign", "--config", str(toml), "--out", str(out), "--limit", "0"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("v2f: refused:") and "safety_factor" in line for line in err)


def test_a_staged_directory_arrives_whole_or_not_at_all(tmp_path):
    out = tmp_path / "a" / "run"
    with pytest.raises(RuntimeError), staged_dir(out) as stage:
        atomic_write_text(stage / "one.txt", "1")
        raise RuntimeError("the second output fails")
    assert not (tmp_path / "a").exists() and list(tmp_path.iterdir()) == []
    with staged_dir(out) as stage:
        atomic_write_text(stage / "one.txt", "1")
        atomic_write_text(stage / "sub" / "two.txt", "2")
    assert sorted(p.name for p in out.rglob("*")) == ["one.txt", "sub", "two.txt"]
    (out / "blocked.txt").mkdir()  # an existing run directory: a clash is found before anything moves
    with pytest.raises(InputError, match=r"blocked\.txt"), staged_dir(out) as stage:
        atomic_write_text(stage / "one.txt", "new")
        atomic_write_text(stage / "blocked.txt", "x")
    assert (out / "one.txt").read_text() == "1"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a", "blocked.txt", "one.txt", "run", "sub", "two.txt"]


def _strict(text: str):
    """json.loads that refuses NaN and Infinity, as JSON parsers outside Python do."""
    return json.loads(text, parse_constant=lambda name: pytest.fail(f"non-standard JSON constant {name}"))


def test_json_written_is_standard_json_with_null_for_a_value_that_is_not_finite(tmp_path):
    data = {"margin": float("inf"), "residual": float("nan"), "rows": [(1.5, -float("inf"))], "ok": True}
    expected = {"margin": None, "residual": None, "rows": [[1.5, None]], "ok": True}
    assert _strict(json_text(data)) == expected
    atomic_write_json(tmp_path / "out.json", data)
    assert _strict((tmp_path / "out.json").read_text()) == expected


def test_out_is_checked_before_the_work(tmp_path):
    a_file = tmp_path / "f"
    a_file.write_text("x")
    with pytest.raises(InputError, match="is a file"):
        check_out(a_file)
    with pytest.raises(InputError, match="is a file, not a directory"):
        check_out(a_file / "below")
    with pytest.raises(InputError, match="is a directory"):
        check_out(tmp_path, "file")
    check_out(tmp_path / "new" / "deeper")


@pytest.mark.parametrize(
    "argv",
    [
        ["train"],
        ["frobnicate"],
        ["sim", "render", "--seed", "-1", "--out", "X"],
        ["dataset", "make", "--seed", "-1", "--out", "X.csv"],
        ["predict", "--model", "m", "--cultivar", "Ajwa", "--hydration", "Normal", "--y0", "abc"],
    ],
)
def test_argparse_errors_are_one_line(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("v2f: error: "), err
    assert list(tmp_path.iterdir()) == []


def test_train_members_zero_and_a_file_out_are_refused_before_training(tmp_path, capsys):
    data = tmp_path / "d.csv"
    data.write_text("not read\n")
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "m"), "--members", "0"]) == 2
    assert main(["train", "--data", str(data), "--out", str(data), "--members", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--members" in err[0] and "'0'" in err[0] and "is a file" in err[1]


def test_dataset_make_leaves_no_csv_when_its_metadata_cannot_be_written(tmp_path):
    (tmp_path / "d.csv.meta.json").mkdir()
    assert main(["dataset", "make", "--n", "3", "--out", str(tmp_path / "d.csv"), "--quiet"]) == 2
    assert [p.name for p in tmp_path.iterdir()] == ["d.csv.meta.json"]


@pytest.mark.parametrize(
    ("files", "says"),
    [
        ({"run.json": "{not json", "result.json": "{}"}, "run.json: not valid JSON"),
        ({"run.json": "[1]", "result.json": "{}"}, "run.json: expected a JSON object"),
        ({"run.json": '{"model": "m", "episode": {}}', "result.json": "{}"}, "run.json: not a run record of format"),
        (
            {"run.json": '{"format": "v2f-run/1", "model": "m", "policy": "v2f", "episode": {}}', "result.json": "{}"},
            "run.json: episode: missing .*cultivar",
        ),
    ],
)
def test_replay_of_a_damaged_run_is_a_one_line_error(tmp_path, files, says):
    from v2f.control.runs import replay

    for name, text in files.items():
        (tmp_path / name).write_text(text)
    np.savez(tmp_path / "states.npz", time_s=np.zeros(1), state=np.zeros((1, 2)))
    with pytest.raises(InputError, match=says):
        replay(tmp_path)
    (tmp_path / "states.npz").write_bytes(b"PK\x03\x04garbage")
    (tmp_path / "run.json").write_text(json.dumps({"model": "m", "episode": {}}))
    with pytest.raises(InputError, match=r"states\.npz: damaged"):
        replay(Path(tmp_path))
