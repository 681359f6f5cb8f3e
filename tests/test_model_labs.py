"""V2F (proposed) against independent truth: a known log-linear law, foreign labs, refusals and one-line errors."""

import json

import numpy as np
import pandas as pd
import pytest
from labs import LOGLINEAR_COEFFICIENTS, loglinear_lab, six_group_lab, skin_lab
from scipy import stats

from v2f.cli import main
from v2f.errors import InputError
from v2f.model.artifacts import load_model, save_model
from v2f.model.conformal import LogConformal
from v2f.model.eps_prior import eps_y_prior
from v2f.model.evaluate import cross_validate, group_folds, interval_calibration
from v2f.model.features import groups_of
from v2f.model.proposed import V2FProposed
from v2f.model.setpoint import GraspEnvelopeConfig, compute_setpoint

LINEAR = {"capacities": ()}  # Stage 2 alone: seconds, not tens of seconds


def test_a_known_log_linear_law_is_recovered():
    frame = loglinear_lab(seed=5, noise=0.02)
    model = V2FProposed(**LINEAR).fit(frame)
    # The Stage-2 weights on the raw logs of Y0, eps_y, A0, Z0 (Stage 1's E* enters too, but it is itself a linear
    # function of the same logs); recover the law through its predictions on a fresh lab of the same law instead.
    fresh = loglinear_lab(seed=6, noise=0.0)
    truth = fresh["stress_y_kPa"].to_numpy()
    np.testing.assert_allclose(model.predict(fresh), truth, rtol=0.03)
    # Elasticity of the prediction in eps_y: the law's exponent.
    bumped = fresh.assign(eps_y=fresh["eps_y"] * 1.01)
    elasticity = np.log(model.predict(bumped) / model.predict(fresh)) / np.log(1.01)
    np.testing.assert_allclose(elasticity, LOGLINEAR_COEFFICIENTS["eps_y"], atol=0.05)


@pytest.mark.parametrize("lab", [skin_lab, six_group_lab])
def test_intervals_hold_on_held_out_groups_of_a_foreign_lab(lab):
    frame = lab(0)
    _, details = cross_validate(frame, lambda: V2FProposed(**LINEAR), group_folds(frame))
    calibration = interval_calibration(pd.concat(details))
    assert 0.85 <= calibration["coverage"] <= 0.95
    assert calibration["above_lower_bound"] >= 0.95


def test_the_intervals_are_calibrated_on_fits_that_left_one_group_out():
    # The independent truth is the model itself, refitted by hand on every group but one: the calibration
    # residuals are its errors on the group it left out (one candidate, so a refit's selection cannot differ).
    frame = skin_lab(0)
    groups = groups_of(frame)
    expected = np.zeros(len(frame))
    for group in np.unique(groups):
        held_out = frame[groups == group]
        refit = V2FProposed(**LINEAR).fit(frame[groups != group])
        expected[groups == group] = np.log(held_out["stress_y_kPa"].to_numpy() / refit.predict(held_out))
    np.testing.assert_allclose(V2FProposed(**LINEAR).fit(frame).conformal_.residuals, expected, atol=1e-6)


def test_a_lab_whose_inner_splits_leave_few_groups_of_seen_levels_still_calibrates():
    # Six groups, five outer folds: some training sets' inner splits hold out only groups of a level they lack;
    # the calibration then falls back on every held-out row instead of refusing the lab.
    frame = six_group_lab(1)
    _, details = cross_validate(frame, lambda: V2FProposed(**LINEAR), group_folds(frame))
    calibration = interval_calibration(pd.concat(details))
    assert calibration["above_lower_bound"] >= 0.95 and calibration["coverage"] >= 0.85


def test_lower_bound_takes_a_new_groups_offset_from_the_t_prediction_interval():
    # No within-group spread: the bound is the textbook 95 % one-sided prediction bound for one more group offset.
    offsets = np.array([-0.1, -0.05, 0.0, 0.02, 0.08, 0.12])
    residuals, groups = np.repeat(offsets, 10), np.repeat([f"g{i}" for i in range(6)], 10)
    expected = offsets.mean() - stats.t.ppf(0.95, 5) * offsets.std(ddof=1) * np.sqrt(1 + 1 / 6)
    bound = LogConformal.fit(residuals, groups).lower_bound(np.zeros(1))
    np.testing.assert_allclose(np.log(bound), expected, atol=0.01)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    frame = skin_lab(1)
    model = V2FProposed(**LINEAR).fit(frame)
    directory = tmp_path_factory.mktemp("proposed")
    save_model(model, directory, {})
    return frame, model, directory


def test_saved_proposed_model_reproduces_predictions_and_prior(trained):
    frame, model, directory = trained
    loaded, metadata = load_model(directory)
    np.testing.assert_array_equal(loaded.predict_details(frame).to_numpy(), model.predict_details(frame).to_numpy())
    prior_case = {"eps_y_from_prior": True, "lower_percentile": 20.0}
    np.testing.assert_array_equal(
        loaded.predict_details(frame, **prior_case).to_numpy(), model.predict_details(frame, **prior_case).to_numpy()
    )
    assert metadata["kind"] == "proposed"
    assert metadata["eps_y_prior"] == eps_y_prior(frame)
    median = float(frame[(frame.date_type == "Barhi") & (frame.hydration_state == "Dried")]["eps_y"].median())
    assert metadata["eps_y_prior"]["by_group"]["Barhi/Dried"] == pytest.approx(median)


def test_lower_bound_below_interval_mean(trained):
    frame, model, _ = trained
    d = model.predict_details(frame.head(20))
    assert (d["sigma_lower_bound_kPa"] < d["sigma_hat_kPa"]).all()
    assert (d["sigma_lower_kPa"] < d["sigma_hat_kPa"]).all() and (d["sigma_hat_kPa"] < d["sigma_upper_kPa"]).all()


def test_out_of_domain_fruit_is_refused(trained):
    frame, model, _ = trained
    row = frame.iloc[0][["date_type", "hydration_state", "Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3", "eps_y"]].to_dict()
    assert compute_setpoint(model, row, GraspEnvelopeConfig(), eps_y_from_prior=False).reason.startswith(
        ("ok", "infeasible")
    )
    huge = compute_setpoint(model, row | {"Y0_cm": 1e6}, GraspEnvelopeConfig(), eps_y_from_prior=False)
    assert not huge.feasible and huge.F_set_N == 0.0 and "Y0_cm 1e+06 lies outside" in huge.reason
    six = V2FProposed(**LINEAR).fit(six_group_lab(0))  # never saw a Moistened date
    unseen = compute_setpoint(
        six, row | {"hydration_state": "Moistened"}, GraspEnvelopeConfig(), eps_y_from_prior=False
    )
    assert not unseen.feasible and "was never seen in training" in unseen.reason


def test_predict_cli_refuses_out_of_domain_with_exit_3(trained, capsys):
    _, _, directory = trained
    argv = ["predict", "--model", str(directory), "--cultivar", "Ajwa", "--hydration", "Normal", "--y0", "9",
            "--z0", "3.5", "--a0", "7.5"]  # fmt: skip
    assert main(argv) == 3
    captured = capsys.readouterr()
    assert json.loads(captured.out)["feasible"] is False
    assert "out of the training domain" in captured.err


def test_too_few_groups_or_rows_get_one_line_errors(tmp_path, capsys):
    frame = skin_lab(0)
    few = frame[frame.date_type == "Ajwa"]  # 3 groups
    with pytest.raises(InputError, match=r"3 \(date_type, hydration_state\) group\(s\)"):
        group_folds(few)
    with pytest.raises(InputError, match="fewer than the 5 folds"):
        group_folds(frame.head(4))
    data = tmp_path / "few.csv"
    few.to_csv(data, index=False)
    for command in ("cv", "train"):
        assert main([command, "--data", str(data), "--out", str(tmp_path / command)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "group(s)" in err


def test_the_stiffness_link_is_the_labs_own_exponent():
    # A lab whose stress follows its measured E* to the power -2 on top of a log-linear law: the slope of the model's
    # residual on its log E* error, what the in-hand refinement moves F_y by, recovers the exponent.
    frame = loglinear_lab(seed=5, noise=0.02)
    e_star = frame["E_kPa"] / (1 - frame["nu"] ** 2)
    frame = frame.assign(stress_y_kPa=frame["stress_y_kPa"] * (e_star / e_star.median()) ** -2.0)
    model = V2FProposed(**LINEAR).fit(frame)
    assert model.stiffness_slope_ == pytest.approx(-2.0, abs=0.1)
    within = np.log(e_star).groupby(groups_of(frame)).transform(lambda g: g - g.mean())
    assert 0 < model.stiffness_log_sd_ <= 1.05 * float(np.sqrt(np.mean(within**2)))  # no more than a group's spread
