"""Policies: paired campaigns, the oracle's set-point, the in-hand stiffness estimator, Wilson intervals and the
report's comparison sections."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from v2f.campaign.plan import CampaignConfig, plan
from v2f.campaign.report import build_report
from v2f.campaign.stats import paired_against, wilson_interval
from v2f.control import CYCLE_PHASES
from v2f.control.policy import FruitTruth, oracle_force_n, resolve_policy
from v2f.control.refine import fit_stiffness, refine_bioyield
from v2f.errors import InputError
from v2f.model.setpoint import GraspEnvelopeConfig, SetPoint
from v2f.physics.geometry import pinch_radii_m
from v2f.physics.hertz import two_plate_deformation_m
from v2f.robot.gripper_2f85 import STROKE_PER_COUNT_M


def _fruit(r):
    return (r.cultivar, r.hydration, r.k)


def test_every_policy_and_safety_factor_meets_the_same_fruits():
    paired = CampaignConfig(
        seed=11,
        cultivars=("Ajwa", "Sagai"),
        hydrations=("Normal",),
        fruits_per_cell=3,
        safety_factors=(0.6, 0.9),
        policies=("v2f", "fixed:0.5", "oracle"),
    )
    rollouts = plan(paired)
    assert len(rollouts) == 2 * 3 * 2 * 3 and len({r.rollout_id for r in rollouts}) == len(rollouts)
    fruits = {}
    for r in rollouts:
        fruits.setdefault(_fruit(r), set()).add((r.seed, r.friction, r.mass_scale, r.stiffness_scale))
    assert all(len(draws) == 1 for draws in fruits.values())  # one fruit per (cell, k), whatever the policy
    assert len({next(iter(d))[0] for d in fruits.values()}) == 6  # and a different one for each (cell, k)
    # A fruit does not depend on the campaign's other cells or axes either.
    alone = plan(CampaignConfig(seed=11, cultivars=("Sagai",), hydrations=("Normal",), fruits_per_cell=3))
    assert {(_fruit(r), r.seed) for r in alone} <= {(_fruit(r), r.seed) for r in rollouts}


def test_assumption_errors_reach_the_envelope_only():
    c = CampaignConfig(
        cultivars=("Ajwa",),
        hydrations=("Normal",),
        fruits_per_cell=1,
        policies=("v2f", "fixed:0.3"),
        assumption_errors=("none", "friction-30%", "density+15%"),
    )
    rollouts = {r.rollout_id: r for r in plan(c)}
    assert len(rollouts) == 3 + 1  # a fixed force cannot be misled by the envelope
    base = rollouts["Ajwa-Normal-v2f-sf0.9-000"]
    low = rollouts["Ajwa-Normal-v2f-sf0.9-friction-30%-000"].overrides(c)
    assert f"scene.pad_friction={base.friction}" in low
    assert f"envelope.friction_coefficient={base.friction * 0.7:.6g}" in low
    assert "envelope.density_g_cm3=1.15" in rollouts["Ajwa-Normal-v2f-sf0.9-density+15%-000"].overrides(c)
    with pytest.raises(InputError, match="assumption_errors"):
        CampaignConfig(assumption_errors=("mass+10%",))


def test_policy_names_resolve_in_one_place():
    assert resolve_policy("fixed:0.3").force_n == 0.3 and resolve_policy("v2f-paper").model == "paper"
    assert resolve_policy("oracle").needs_truth and resolve_policy("v2f-refine").refines_in_hand
    assert not resolve_policy("v2f").fast and resolve_policy("fixed:0.3+fast").fast
    bad_names = ("fixed:", "fixed:-1", "fixed:nan", "v3f", "v2f-least:p0", "v2f-least:p60", "v2f:pten", "oracle:p20")
    for bad in (*bad_names, "v2f+slow", "v2f+fast+fast", "v2f:", "oracle:"):
        with pytest.raises(InputError, match=r"policy|fixed|percentile"):
            resolve_policy(bad)


def test_a_percentile_suffix_moves_only_the_lower_bound():
    least = resolve_policy("v2f-least:p20")
    assert least.name == "v2f-least:p20" and type(least).__name__ == "V2FLeast" and least.lower_bound_percentile == 20.0
    envelope = GraspEnvelopeConfig(safety_factor=0.8)
    assert least.envelope_for(envelope) == GraspEnvelopeConfig(safety_factor=0.8, lower_bound_percentile=20.0)
    assert resolve_policy("v2f-least").envelope_for(envelope) is envelope
    assert resolve_policy("v2f-paper:p10").model == "paper"


def test_oracle_grips_between_the_true_slip_and_bioyield_forces():
    envelope = GraspEnvelopeConfig(safety_factor=0.9, max_acceleration_m_s2=0.5, slip_margin_required=1.5)
    truth = FruitTruth(bioyield_force_n=0.8, mass_kg=0.010, friction_coefficient=0.5)
    slip = 0.010 * (9.80665 + 0.5) / (2 * 0.5)  # m (g + a) / (2 mu) = 0.10307 N
    force, _ = oracle_force_n(truth, envelope)
    assert force == pytest.approx(math.sqrt(1.5 * slip * 0.9 * 0.8), rel=1e-12)
    assert 1.5 * slip < force < 0.9 * 0.8
    empty, reason = oracle_force_n(FruitTruth(0.15, 0.010, 0.5), envelope)
    assert empty == 0.0 and "no force" in reason


def _setpoint(f_set, f_y, f_slip, feasible=True):
    return SetPoint(
        inputs={}, E_kPa=500.0, nu=0.4, sigma_H_raw_kPa=1.0, hertz_scale=1.0, sigma_H_kPa=1.0, r_hat_kPa=0.0,
        sigma_hat_kPa=1.0, sigma_interval_kPa=(0.8, 1.2), sigma_lower_bound_kPa=0.85, eps_y_from_prior=True, E_star_log_sd=0.12, F_y_E_star_slope=-1.2,
        area_cm2=6.0,
        mass_g=10.0,
        F_y_N=f_y, F_y_lower_N=f_set / 0.9, F_set_N=f_set, F_slip_N=f_slip, slip_margin=f_set / f_slip,
        bioyield_margin=f_y / f_set, feasible=feasible, reason="ok" if feasible else "infeasible envelope",
        envelope={},
    )  # fmt: skip


def test_the_least_force_policy_grips_at_the_envelope_floor():
    envelope = GraspEnvelopeConfig(safety_factor=0.9, slip_margin_required=1.5)
    policy = resolve_policy("v2f-least")
    held = policy.decide(_setpoint(f_set=0.9, f_y=1.2, f_slip=0.1), envelope, None)
    assert held.F_set_N == pytest.approx(0.15) and held.slip_margin == 1.5 and held.feasible
    assert held.bioyield_margin == pytest.approx(1.2 / 0.15) and "v2f-least" in held.reason
    refused = _setpoint(f_set=0.12, f_y=0.16, f_slip=0.1, feasible=False)  # 0.12 N < 1.5 x 0.1 N: no band
    assert policy.decide(refused, envelope, None) is refused
    assert resolve_policy("v2f").decide(_setpoint(0.9, 1.2, 0.1), envelope, None).F_set_N == 0.9


def _closing_curve(e_star_pa, width_m, length_m, pad_n_m, counts, noise_n=0.0, seed=0):
    """POS counts and load-cell forces of a fruit of modulus E* closing one count at a time (the forward model)."""
    r1, r1p = pinch_radii_m(width_m, length_m)
    rng = np.random.default_rng(seed)
    forces = []
    for n in range(counts):
        closing = 0.0004 + n * STROKE_PER_COUNT_M  # first count 0.4 mm past touch
        forces.append(
            brentq(lambda f, x=closing: 2 * f / pad_n_m + two_plate_deformation_m(f, r1, r1p, e_star_pa) - x, 0.0, 50.0)
        )
    return 150 + np.arange(counts), np.array(forces) + noise_n * rng.standard_normal(counts)


def test_stiffness_fit_recovers_a_known_modulus():
    pos, force = _closing_curve(8e5, 0.028, 0.035, 500.0, counts=10)
    fit = fit_stiffness(pos, force, 0.028, 0.035, 1 / 500.0)
    assert fit.e_star_pa == pytest.approx(8e5, rel=1e-6) and fit.rel_se < 1e-6
    pos, noisy = _closing_curve(8e5, 0.028, 0.035, 500.0, counts=10, noise_n=0.004, seed=3)
    fit = fit_stiffness(pos, noisy, 0.028, 0.035, 1 / 500.0)
    assert abs(math.log(fit.e_star_pa / 8e5)) < 3 * fit.rel_se + 0.05
    assert fit_stiffness(pos[:3], noisy[:3], 0.028, 0.035, 1 / 500.0) is None  # too few points to trust


Z90 = 1.6448536269514722  # the normal quantile at the lower end of a two-sided 90 % interval (and at the 5th)


def test_refinement_moves_the_bioyield_force_as_the_square_of_the_compliance():
    pos, force = _closing_curve(8e5, 0.028, 0.035, 500.0, counts=10)
    fit = fit_stiffness(pos, force, 0.028, 0.035, 1 / 500.0)
    nu = 0.4
    e_hat = 4e5 * (1 - nu**2)  # the model thought E* = 400 kPa: the fruit is twice as stiff, F_y a quarter
    r = refine_bioyield(fit, e_hat, nu, f_y_hat_n=1.0, f_y_interval_low_n=0.5, e_star_log_sd=0.1, f_y_slope=-2.0)
    assert r.F_y_measured_N == pytest.approx(0.25, rel=1e-5)
    assert r.F_y_posterior_N == pytest.approx(0.25, rel=1e-3)  # an exact fit outweighs the stiffness prior
    # ...but only the stiffness's part of the spread goes: the rest (bioyield pressure, eps_y) stays in the bound.
    prior_sd = math.log(1.0 / 0.5) / Z90
    rest_sd = math.sqrt(prior_sd**2 - 4 * 0.1**2)
    assert r.F_y_lower_N == pytest.approx(0.25 * math.exp(-Z90 * rest_sd), rel=1e-3)
    pos, noisy = _closing_curve(8e5, 0.028, 0.035, 500.0, counts=10, noise_n=0.004, seed=3)
    fit = fit_stiffness(pos, noisy, 0.028, 0.035, 1 / 500.0)
    median = refine_bioyield(fit, e_hat, nu, 1.0, 0.5, 0.1, -2.0, lower_percentile=50.0)
    assert median.F_y_lower_N == pytest.approx(median.F_y_posterior_N)  # the 50th percentile is the median
    bound = refine_bioyield(fit, e_hat, nu, 1.0, 0.5, 0.1, -2.0)
    assert bound.F_y_posterior_N == median.F_y_posterior_N and bound.F_y_lower_N < median.F_y_lower_N


def test_an_uninformative_closing_curve_leaves_the_prior_as_it_was():
    pos, force = _closing_curve(8e5, 0.028, 0.035, 500.0, counts=10)
    exact = fit_stiffness(pos, force, 0.028, 0.035, 1 / 500.0)
    vague = replace(exact, rel_se=1e3)  # a fit that says nothing about the stiffness
    r = refine_bioyield(vague, 4e5 * (1 - 0.4**2), 0.4, 1.0, 0.5, e_star_log_sd=0.1, f_y_slope=-2.0)
    assert r.F_y_posterior_N == pytest.approx(1.0, rel=1e-4)
    assert r.F_y_lower_N == pytest.approx(0.5, rel=1e-4)  # the prior's own 5th percentile: its 90 % interval's end
    # The variance splits without loss: a fit as good as the stiffness prior halves that part of it.
    halved = refine_bioyield(replace(exact, rel_se=0.1), 4e5 * 0.84, 0.4, 1.0, 0.5, e_star_log_sd=0.1, f_y_slope=-2.0)
    prior_sd = math.log(2.0) / Z90
    expected_sd = math.sqrt(prior_sd**2 - 4 * 0.1**2 + 4 * 0.1**2 / 2)
    assert halved.F_y_posterior_N == pytest.approx(0.25**0.5, rel=1e-3)  # half way to the measurement, in logs
    assert halved.F_y_lower_N == pytest.approx(0.25**0.5 * math.exp(-Z90 * expected_sd), rel=1e-3)


def test_the_refinement_follows_the_models_slope_and_never_claims_to_know_f_y():
    pos, force = _closing_curve(8e5, 0.028, 0.035, 500.0, counts=10)
    exact = fit_stiffness(pos, force, 0.028, 0.035, 1 / 500.0)  # twice the stiffness the model predicted
    e_hat, prior_sd = 4e5 * (1 - 0.4**2), math.log(2.0) / Z90
    flatter = refine_bioyield(exact, e_hat, 0.4, 1.0, 0.5, e_star_log_sd=0.1, f_y_slope=-1.0)
    assert flatter.F_y_posterior_N == pytest.approx(0.5, rel=1e-3)  # (E* / E*_hat)^b with b = -1
    assert flatter.F_y_lower_N == pytest.approx(0.5 * math.exp(-Z90 * math.sqrt(prior_sd**2 - 0.1**2)), rel=1e-3)
    # A stiffness spread that would explain more than the whole prior: capped at 3/4 of its variance.
    capped = refine_bioyield(exact, e_hat, 0.4, 1.0, 0.5, e_star_log_sd=1.0, f_y_slope=-2.0)
    assert capped.F_y_posterior_N == pytest.approx(0.25, rel=1e-3)
    assert capped.F_y_lower_N == pytest.approx(0.25 * math.exp(-Z90 * 0.5 * prior_sd), rel=1e-3)
    with pytest.raises(ValueError, match="stiffness spread"):
        refine_bioyield(exact, e_hat, 0.4, 1.0, 0.5, e_star_log_sd=float("nan"), f_y_slope=-2.0)


def test_wilson_interval_matches_its_definition():
    z = 1.959963984540054
    assert wilson_interval(0, 10)[1] == pytest.approx(z * z / (10 + z * z))
    # The bounds solve |p - 0.7| = z sqrt(p (1 - p) / 20).
    lo, hi = wilson_interval(14, 20)
    root = lambda p: (p - 0.7) ** 2 - z * z * p * (1 - p) / 20  # noqa: E731
    assert lo == pytest.approx(brentq(root, 0.0, 0.7)) and hi == pytest.approx(brentq(root, 0.7, 1.0))
    assert wilson_interval(0, 0) == (0.0, 1.0)


def _row(policy, cultivar, k, success, damage=False, slip=False, outcome="placed"):
    from v2f.campaign.runner import RESULT_ROW

    unmeasured = dict.fromkeys(RESULT_ROW.schema)  # every column of a row; a number not measured is null
    rollout = {"seed": k, "friction": 0.5, "mass_scale": 1.0, "stiffness_scale": 1.0, "pads": "foam"}
    rollout |= {"cell": "collaborative", "home": "near"}
    return (
        unmeasured
        | rollout
        | {
            "mujoco_warnings": 0,
            "rollout_id": f"{cultivar}-Normal-{policy}-sf0.9-{k:03d}",
            "policy": policy,
            "cultivar": cultivar,
            "hydration": "Normal",
            "k": k,
            "safety_factor": 0.9,
            "assumption_error": "none",
            "outcome": outcome,
            "success": success,
            "damage": damage,
            "slip": slip,
            "drop": False,
            "residual_mm": 0.01,
            "force_error_N": 0.0,
            "F_y_N": 0.9,
            "F_slip_N": 0.05,
            "F_y_true_N": 1.0,
            "F_y_refined_N": 1.1 if policy == "v2f-refine" else None,
            "E_star_hat_kPa": 700.0,
            "E_star_measured_kPa": 690.0,
            "probed": False,
            "cycle_time_s": 8.0,
            **{f"phase_{p}_s": 0.8 for p in CYCLE_PHASES},
        }
    )


def test_report_compares_policies_with_intervals_and_pairs(tmp_path):
    rows = [_row("v2f", "Ajwa", k, success=k != 0, damage=k == 0) for k in range(4)]
    rows += [_row("fixed:0.5", "Ajwa", k, success=k != 1, damage=k == 1) for k in range(4)]
    rows += [_row("v2f-refine", "Ajwa", k, success=k > 1, outcome="placed" if k > 1 else "released") for k in range(4)]
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    import pandas as pd

    from v2f.campaign.report import campaign_rows

    frame = campaign_rows(rows)
    assert paired_against(frame, "fixed:0.5", "v2f") == {
        "pairs": 4,
        "saved": 1,
        "lost": 1,
        "both_success": 2,
        "gained": 0,
        "harmed": 0,
    }
    # Against the refining arm, which released fruits 0 and 1 unharmed: the fixed force placed one, damaged the other.
    paired = paired_against(frame, "fixed:0.5", "v2f-refine")
    assert (paired["gained"], paired["harmed"], paired["saved"], paired["lost"]) == (1, 1, 0, 0)
    assert isinstance(frame, pd.DataFrame)
    html_path, md_path = build_report(tmp_path)
    md = md_path.read_text()
    for title in ("policies compared", "Paired against v2f", "Policies per cell", "In-hand refinement"):
        assert title in md
    lo, hi = wilson_interval(3, 4)
    assert f"| v2f | 4 | 0.750 [{lo:.2f}, {hi:.2f}] |" in md
    assert "| v2f-refine | 4 | 0.500" in md and f"0.500 [{wilson_interval(2, 4)[0]:.2f}" in md  # released: refused
    assert "policies.png" in md and html_path.read_text().count("data:image/png;base64,") >= 3


def test_report_breaks_the_cycle_into_phases_counts_in_hand_decisions_and_writes_no_nan(tmp_path):
    rows = [_row("v2f", "Ajwa", k, success=k != 0, damage=k == 0) for k in range(4)]  # 1 in 4 damaged: no rate
    outcomes = ("placed", "released", "set aside", "placed")
    rows += [_row("v2f-probe", "Ajwa", k, success=k != 1, outcome=outcomes[k]) for k in range(4)]
    rows[4]["probed"] = rows[5]["probed"] = True  # vision refused fruits 0 and 1: one placed, one released
    rows[5]["damage"] = True  # the closing passed its bioyield before the release
    rows[6]["success"] = False
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    _, md_path = build_report(tmp_path)
    md = md_path.read_text()
    assert "Cycle time by phase" in md and "phases.png" in md and (tmp_path / "phases.png").is_file()
    # Ten phases of 0.8 s each, grouped: perceive and predict 1.6, approach 0.8, close 0.8, transport 2.4, ...
    assert "| v2f-probe | 2 | 1.6 | 0.8 | 0.8 | 2.4 | 0.8 | 1.6 | 8.0 |" in md
    assert "| v2f-probe | 4 | 2 | 1 | 1 | 1 | 1 | 1 |" in md  # probed 2, placed 1, released 1, set aside 1, ...
    assert "nan" not in md.lower() and "| None" not in md
    assert "| v2f | 4 | 0.750" in md and " - |" in md  # v2f damaged 25 %: its fruits per hour are not counted


def _campaign(tmp_path, seed: int, damaged_by_p20: int):
    from v2f.campaign.runner import CAMPAIGN_FORMAT

    directory = tmp_path / f"seed{seed}"
    directory.mkdir()
    CAMPAIGN_FORMAT.write(directory / CAMPAIGN_FORMAT.file, json.loads(json.dumps(CampaignConfig(seed=seed).__dict__)))
    rows = [_row("v2f", "Ajwa", k, success=k < 14) for k in range(20)]
    rows += [_row("v2f:p20+fast", "Ajwa", k, success=k >= damaged_by_p20, damage=k < damaged_by_p20) for k in range(20)]
    rows += [_row("v2f-probe+fast", "Ajwa", k, success=k < 15) for k in range(20)]
    rows += [_row("oracle+fast", "Ajwa", k, success=True) for k in range(20)]
    (directory / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return directory


def test_the_default_rule_weighs_the_worst_seeds_damage_and_never_picks_the_oracle(tmp_path):
    from v2f.campaign.rule import write_rule

    # p20 places the most at both seeds but damages 1 in 20 at one of them; the oracle places everything.
    dirs = [_campaign(tmp_path, 11, 0), _campaign(tmp_path, 12, 1)]
    choice, text = write_rule(dirs, tmp_path / "rule")
    assert choice == "v2f-probe+fast" and "The rule picks `v2f-probe+fast`." in text
    table = (tmp_path / "rule" / "default_rule.csv").read_text()
    assert "1/20" in table and (tmp_path / "rule" / "default_rule.md").is_file()
    with pytest.raises(InputError, match="two or more seeds"):
        write_rule(dirs[:1], tmp_path / "rule")


def test_a_tiny_policy_campaign_runs_every_policy_on_one_fruit(small_model_dir, tmp_path):
    from v2f.campaign.runner import run_campaign

    out = tmp_path / "run"
    shutil.copytree(small_model_dir, out / "model")
    campaign = CampaignConfig(
        name="tiny",
        seed=5,
        cultivars=("Ajwa",),
        hydrations=("Normal",),
        fruits_per_cell=1,
        policies=("v2f", "v2f-refine", "v2f-probe", "fixed:0.3", "oracle"),
    )
    rows = run_campaign(campaign, out, workers=1, progress=False)
    by_policy = {r["policy"]: r for r in rows}
    assert (
        set(by_policy) == {"v2f", "v2f-refine", "v2f-probe", "fixed:0.3", "oracle"}
        and len({r["seed"] for r in rows}) == 1
    )
    assert by_policy["fixed:0.3"]["F_set_N"] == 0.3
    truth = by_policy["v2f"]["F_y_true_N"]
    assert all(r["F_y_true_N"] == truth for r in rows)  # one fruit, one truth
    if by_policy["oracle"]["outcome"] != "refused":
        assert by_policy["oracle"]["F_set_N"] < 0.9 * truth
