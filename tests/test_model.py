"""The V2F model: Stage 2 closed form, alpha = 1, GroupKFold, beating the mean, artifacts, bad features."""

import json

import numpy as np
import pandas as pd
import pytest

from v2f.cli import main
from v2f.errors import InputError
from v2f.lab.dataset import make_dataset
from v2f.model.artifacts import load_model, save_model
from v2f.model.eps_prior import with_prior_eps_y
from v2f.model.evaluate import cross_validate, group_folds, holdout_split
from v2f.model.features import feature_matrix, groups_of
from v2f.model.v2f_model import V2FModel, hertz_stress_kpa

FAST = {"n_members": 2, "epochs": 400, "patience": 40}


@pytest.fixture(scope="module")
def frame():
    return make_dataset(270, seed=21)


def test_stage2_equals_the_papers_closed_form(frame):
    x = feature_matrix(frame)
    e, nu = frame["E_kPa"].to_numpy(), frame["nu"].to_numpy()
    y0, a0, eps = frame["Y0_cm"].to_numpy(), frame["A0_cm2"].to_numpy(), frame["eps_y"].to_numpy() / 100
    expected = 4 / 3 * e / (1 - nu**2) * np.sqrt(y0) * (eps * y0) ** 1.5 / a0
    np.testing.assert_allclose(hertz_stress_kpa(e, nu, x), expected, rtol=1e-12)


@pytest.mark.slow  # full-size fits
def test_alpha_one_predicts_the_hertz_stress(frame):
    model = V2FModel(alpha=1.0, learn_hertz_scale=False, **FAST).fit(frame)
    details = model.predict_details(frame)
    np.testing.assert_allclose(
        details["sigma_hat_kPa"], details["sigma_H_raw_kPa"], atol=0.02 * frame.stress_y_kPa.std()
    )
    assert model.hertz_scale_ == 1.0


def test_group_kfold_never_shares_a_group(frame):
    groups = groups_of(frame)
    folds = group_folds(frame)
    assert len(folds) == 5
    for train, val in folds:
        assert set(groups[train]).isdisjoint(groups[val])
    seen = np.concatenate([val for _, val in folds])
    assert sorted(seen) == list(range(len(frame)))
    train, val = holdout_split(frame, seed=0)
    assert set(groups[train]).isdisjoint(groups[val])


@pytest.mark.slow  # full-size fits
def test_v2f_beats_the_mean_baseline(frame):
    from v2f.model.baselines import BASELINES

    folds = group_folds(frame)
    v2f, _ = cross_validate(frame, lambda: V2FModel(**FAST), folds)
    mean, _ = cross_validate(frame, lambda: BASELINES["Mean"](0), folds)
    v2f_rmse = np.mean([r["val_rmse"] for r in v2f])
    mean_rmse = np.mean([r["val_rmse"] for r in mean])
    assert v2f_rmse < 0.7 * mean_rmse
    assert np.mean([r["val_r2"] for r in v2f]) > np.mean([r["val_r2"] for r in mean]) + 0.3


@pytest.mark.slow  # full-size fits
def test_training_is_deterministic_for_a_seed(frame):
    a = V2FModel(seed=3, **FAST).fit(frame).predict(frame)
    b = V2FModel(seed=3, **FAST).fit(frame).predict(frame)
    np.testing.assert_array_equal(a, b)


@pytest.fixture(scope="module")
def saved(frame, tmp_path_factory):
    directory = tmp_path_factory.mktemp("model")
    model = V2FModel(seed=1, **FAST).fit(frame)
    save_model(model, directory, {})
    return model, directory


def test_saved_model_reproduces_predictions_exactly(frame, saved):
    model, directory = saved
    loaded, metadata = load_model(directory)
    np.testing.assert_array_equal(loaded.predict_details(frame).to_numpy(), model.predict_details(frame).to_numpy())
    assert metadata["feature_order"][0] == "Y0_cm"
    assert metadata["params"]["seed"] == 1


def test_tampered_or_truncated_artifacts_are_refused(saved, tmp_path):
    import shutil

    _, directory = saved
    for name, damage in (
        ("stage3_member0.safetensors", lambda b: b[: len(b) // 2]),
        ("stage1_E.skops", lambda b: b[:-10] + b"0123456789"),
    ):
        copy = tmp_path / name
        shutil.copytree(directory, copy)
        (copy / name).write_bytes(damage((copy / name).read_bytes()))
        with pytest.raises(InputError, match="checksum mismatch"):
            load_model(copy)
    with pytest.raises(InputError, match="not a model directory"):
        load_model(tmp_path / "nothing")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda f: f.drop(columns=["A0_cm2"]), "missing feature"),
        (lambda f: f.assign(Y0_cm=np.nan), "Y0_cm is missing or not a finite number"),
        (lambda f: f.assign(date_type="Medjool"), "unknown category 'Medjool'"),
        (lambda f: f.assign(eps_y=-1.0), "eps_y must be positive"),
    ],
)
def test_bad_features_get_clear_errors(frame, saved, edit, message):
    model, _ = saved
    with pytest.raises(InputError, match=message):
        model.predict(edit(frame.head(3).copy()))


def test_uncertainty_interval_contains_the_mean(frame, saved):
    model, _ = saved
    d = model.predict_details(frame.head(20))
    assert (d["sigma_lower_kPa"] < d["sigma_hat_kPa"]).all() and (d["sigma_hat_kPa"] < d["sigma_upper_kPa"]).all()


def test_predict_cli_setpoint_is_safe_by_construction(frame, saved, capsys, tmp_path):
    _, directory = saved
    fruit = ["predict", "--model", str(directory), "--cultivar", "Ajwa", "--hydration", "Normal"]
    argv = [*fruit, "--y0", "2.8", "--z0", "3.5", "--a0", "7.5"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["F_slip_N"] * out["envelope"]["slip_margin_required"] <= out["F_set_N"] <= out["F_y_N"]
    assert out["F_y_N"] == pytest.approx(out["sigma_hat_kPa"] * 7.5 * 0.1)
    normal_ajwa = frame[(frame.date_type == "Ajwa") & (frame.hydration_state == "Normal")]
    assert out["inputs"]["eps_y"] == pytest.approx(normal_ajwa["eps_y"].median())  # the group's training prior
    measurement = tmp_path / "m.json"
    measurement.write_text(json.dumps({"Y0_cm": 2.8, "Z0_cm": 3.5, "A0_cm2": 7.5}))
    assert main([*fruit, "--measurement", str(measurement)]) == 0
    assert json.loads(capsys.readouterr().out)["F_set_N"] == pytest.approx(out["F_set_N"])
    # A heavy, slippery load makes the envelope infeasible: refused with a reason and a non-zero exit.
    code = main([*argv, "--set", "friction_coefficient=0.1", "--set", "max_acceleration_m_s2=20"])
    captured = capsys.readouterr()
    assert code == 3
    assert json.loads(captured.out)["feasible"] is False
    assert "infeasible envelope" in captured.err


def test_predict_cli_bad_input(saved, capsys):
    _, directory = saved
    code = main(["predict", "--model", str(directory), "--cultivar", "Deglet", "--hydration", "Normal", "--y0", "2"])
    err = capsys.readouterr().err
    assert code == 2 and "--cultivar: unknown cultivar 'Deglet'" in err
    code = main(["predict", "--model", str(directory), "--cultivar", "Ajwa", "--hydration", "Normal", "--y0", "2"])
    assert code == 2 and "--z0, --a0: required" in capsys.readouterr().err


@pytest.mark.slow  # the cv of every model and the ablation
def test_cv_and_ablation_commands_write_their_outputs(tmp_path, capsys):
    data = tmp_path / "d.csv"
    make_dataset(180, seed=2).to_csv(data, index=False)
    assert (
        main(
            [
                "ablate-alpha",
                "--data",
                str(data),
                "--alphas",
                "0,1",
                "--seeds",
                "1",
                "--out",
                str(tmp_path / "ab"),
                "--quiet",
            ]
        )
        == 0
    )
    summary = pd.read_csv(tmp_path / "ab" / "ablation.csv")
    assert set(summary["variant"]) == {"V2F", "Stage 2 alone (Hertz)", "Stage 3 without Stage 2 (data MLP)"}
    assert (tmp_path / "ab" / "alpha_ablation.png").stat().st_size > 1000
    assert main(["ablate-alpha", "--data", str(data), "--alphas", "0,2", "--out", str(tmp_path / "x")]) == 2
    capsys.readouterr()


def test_the_prior_eps_y_bound_covers_fruits_whose_strain_nobody_measured(small_model):
    """The controller predicts with the group's eps_y prior: fresh lab fruits (a seed no fit saw) must lie above the
    bound calibrated for that, where the bound calibrated on measured strains misses a third of them."""
    model, _ = small_model
    fresh = make_dataset(600, 424242, progress=False)
    truth = fresh["stress_y_kPa"].to_numpy()
    camera = with_prior_eps_y(fresh, model.eps_y_prior_)
    prior_bound = model.predict_details(camera, eps_y_from_prior=True)["sigma_lower_bound_kPa"].to_numpy()
    measured_bound = model.predict_details(camera)["sigma_lower_bound_kPa"].to_numpy()
    assert np.mean(truth >= prior_bound) >= 0.93
    assert np.mean(truth >= measured_bound) < 0.8


def test_the_camera_bound_experiment_reports_a_consistent_trade_off(small_model):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "experiments" / "camera_bound.py"
    spec = importlib.util.spec_from_file_location("camera_bound", path)
    experiment = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(experiment)
    model, _ = small_model
    table = experiment.frontier(model, make_dataset(200, 31, progress=False), [5.0, 30.0], seed=1)
    assert list(table.percentile) == ["oracle", "5", "30"]
    bold, careful = table.iloc[2], table.iloc[1]
    assert careful.accepted <= bold.accepted and careful.damaged <= bold.damaged
    np.testing.assert_allclose(table.placed_intact.iloc[1:] + table.damaged.iloc[1:], table.accepted.iloc[1:])
    cov = experiment.coverage(model, make_dataset(200, 32, progress=False))
    assert cov["above_bound_prior_calibration"] > cov["above_bound_measured_calibration"]
