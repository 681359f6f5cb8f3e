"""The in-hand decision (`v2f-probe`): its bound against the distribution that generated the data and against fresh
lab fruits, and the controller's three decisions in the twin."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from v2f.control.episode import EpisodeConfig, run_episode
from v2f.control.policy import resolve_policy
from v2f.errors import InputError
from v2f.lab.dataset import make_dataset
from v2f.model.eps_prior import with_prior_eps_y
from v2f.model.features import TARGET
from v2f.model.in_hand import InHandBound
from v2f.model.v2f_model import V2FModel


def _synthetic(rng: np.random.Generator, groups: int, per_group: int, slope: float):
    """Residuals r = slope delta + u, u a group offset (sd 0.1) plus a within-group part (sd 0.3)."""
    offsets = rng.normal(0.0, 0.1, groups)
    labels = np.repeat([f"g{i}" for i in range(groups)], per_group)
    delta = rng.normal(0.0, 0.15, labels.size)
    u = np.repeat(offsets, per_group) + rng.normal(0.0, 0.3, labels.size)
    return slope * delta + u, delta, labels


def test_the_bound_recovers_the_slope_and_covers_fresh_draws_of_new_groups():
    rng = np.random.default_rng(5)
    bound = InHandBound.fit(*_synthetic(rng, 8, 60, -1.5))
    assert bound.slope == pytest.approx(-1.5, abs=0.25)
    r, delta, _ = _synthetic(rng, 40, 50, -1.5)  # fruits of 40 groups the fit never saw, log sigma_hat = 0
    lower = np.array([np.log(bound.lower_bound_kpa(0.0, d, 0.0, 5.0)) for d in delta])
    assert 0.93 <= np.mean(r >= lower) <= 0.99  # the one-sided 95 % bound, within its sampling spread
    # Knowing delta narrows the bound: the unconditional residuals' 5 % quantile lies lower.
    assert np.quantile(r, 0.05) < np.median(lower - bound.slope * delta)


def test_a_noisy_measurement_is_weighed_against_the_held_out_spread_and_a_useless_one_teaches_nothing():
    bound = InHandBound.fit(*_synthetic(np.random.default_rng(6), 8, 60, -1.5))
    assert bound.delta_sd == pytest.approx(0.15, rel=0.15)  # the synthetic stiffness errors' spread
    u_only = bound.conformal.lower_bound(np.array([np.log(10.0) + bound.slope * 0.1]), 5.0)[0]
    assert bound.lower_bound_kpa(np.log(10.0), 0.1, 0.0, 5.0) == pytest.approx(u_only)  # exact: slope x delta
    # Useless (se 100 x the spread): the same bound whichever way it reads, below u's alone by |slope| z s.
    far_low, far_high = (bound.lower_bound_kpa(0.0, d, 15.0, 5.0) for d in (-0.3, 0.3))
    assert far_low == pytest.approx(far_high, rel=1e-3)
    u_zero = bound.conformal.lower_bound(np.array([0.0]), 5.0)[0]
    assert np.log(u_zero / far_low) == pytest.approx(abs(bound.slope) * 1.6448536 * bound.delta_sd, rel=1e-3)
    for delta in (-0.1, 0.0, 0.1):  # a little noise costs more than it shifts
        assert bound.lower_bound_kpa(0.0, delta, 0.1, 5.0) < bound.lower_bound_kpa(0.0, delta, 0.0, 5.0)
    low, high = bound.delta_range
    assert bound.covers(low) and bound.covers(high) and not bound.covers(high + 0.01) and not bound.covers(low - 0.01)
    # A noisy fit beyond the range may still be a calibrated fruit: only its whole 99 % interval outside is not.
    assert bound.covers(high + 0.25, 0.1) and not bound.covers(high + 0.27, 0.1)


def test_a_trained_models_in_hand_bound_covers_fresh_lab_fruits(small_model):
    # The lab's own fruits, drawn at a seed the model never saw; delta from the lab's measured E and nu.
    model = small_model[0]
    fresh = make_dataset(600, 424243, progress=False)
    frame = with_prior_eps_y(fresh, model.eps_y_prior_)
    detail = model.predict_details(frame, eps_y_from_prior=True, lower_percentile=5.0)
    e_star = np.log(fresh.E_kPa.to_numpy(float)) - np.log1p(-(np.clip(fresh.nu.to_numpy(float), 0, 0.499) ** 2))
    e_star_hat = np.log(detail.E_kPa.to_numpy()) - np.log1p(-(detail.nu.to_numpy() ** 2))
    log_hat, truth = np.log(detail.sigma_hat_kPa.to_numpy()), fresh[TARGET].to_numpy(float)
    lower = np.array(
        [model.in_hand_.lower_bound_kpa(h, d, 0.0, 5.0) for h, d in zip(log_hat, e_star - e_star_hat, strict=True)]
    )
    assert np.mean(truth >= lower) >= 0.93


def _probe(small_model, config: EpisodeConfig, policy: str = "v2f-probe"):
    return run_episode(config, *small_model, policy=resolve_policy(policy), rescan_deformed=False)


def _soft_pads(config: EpisodeConfig) -> EpisodeConfig:
    """The rig with 100 N/m layers behind the pads: a POS count adds ~0.02 N, so a probe below a Sagai's Coulomb
    minimum gets its counts (the foam's 500 N/m add ~0.09 N: one or two)."""
    return replace(config, scene=replace(config.scene, pads="100"))


def test_a_refused_fruit_the_pads_cannot_probe_is_refused_at_home(small_model):
    # A Normal Sagai: vision's lower-bound F_y leaves no force above the slip floor (test_episode's refusal).
    result = _probe(small_model, EpisodeConfig(cultivar="Sagai", hydration="Normal", seed=3))
    log = result.log
    assert log.outcome == "refused" and not log.probed and "no probe: about" in log.reason, log.reason
    assert log.cycle_time_s < 0.5 and not log.force_trace  # the arm never left home


def test_a_fruit_vision_refuses_is_probed_below_its_coulomb_minimum_unharmed(small_model):
    result = _probe(small_model, _soft_pads(EpisodeConfig(cultivar="Sagai", hydration="Normal", seed=3)))
    setpoint, log = result.log.setpoint, result.log
    assert log.probed and log.outcome in ("released", "placed", "set aside"), log.events
    ceiling = min(setpoint.F_slip_N, setpoint.F_set_N)  # at the default 5th percentile, the camera's own bound
    probe = [f for _, _, f in log.force_trace if f > 0.02]
    assert len(probe) >= 4 and probe[3] <= ceiling + 0.03  # the fit's counts, each below the ceiling + one count
    assert result.checks.damage is False


def test_a_bolder_percentile_probes_no_harder_than_the_cameras_95_percent_bound(small_model):
    # The envelope's density stated at 2 g/cm3 doubles the Coulomb minimum, so that both set-points lie below it:
    # the 10th percentile's is the higher, and the probe still stops at the 5th percentile's.
    base = _soft_pads(EpisodeConfig(cultivar="Sagai", hydration="Normal", seed=3))
    config = replace(base, envelope=replace(base.envelope, density_g_cm3=2.0))
    default, bolder = _probe(small_model, config), _probe(small_model, config, "v2f-probe:p10")
    low, high = (min(r.log.setpoint.F_slip_N, r.log.setpoint.F_set_N) for r in (default, bolder))
    assert bolder.log.probed and high > low + 0.01  # its own set-point would let the probe press harder
    cautious = default.log.setpoint.F_set_N  # 0.9 x the 5th percentile's bound
    assert any(f"touching up to {cautious:.3f} N" in e for e in bolder.log.events), bolder.log.events


def test_a_gripped_fruits_target_follows_its_in_hand_bound(small_model):
    result = _probe(small_model, EpisodeConfig(cultivar="Ajwa", seed=3))
    log, r = result.log, result.log.refinement
    assert log.outcome == "placed" and not log.probed and r is not None and r.n_points >= 4
    assert log.hold_force_n <= 0.9 * r.F_y_lower_N + 0.1  # the half-increment stop: within one count
    assert result.checks.success


def test_a_stiffness_outside_the_calibration_sets_the_fruit_aside(small_model):
    # Pads stated 40 % stiffer than the twin's (700 N/m against 500): more of the closing is put down to the fruit,
    # which reads about exp(-1.3) as stiff as predicted, beyond any held-out fruit's error; no bound is trusted.
    base = EpisodeConfig(cultivar="Ajwa", seed=3)
    result = _probe(small_model, replace(base, controller=replace(base.controller, pads="700")))
    assert result.log.outcome == "set aside" and "outside the calibrated" in result.log.reason
    assert result.checks.success is False and result.world.samples[-1].contact_force_n == (0.0, 0.0)


def test_the_probe_refuses_the_paper_model():
    with pytest.raises(InputError, match=r"needs V2F \(proposed\)"):
        resolve_policy("v2f-probe").check_model(V2FModel())
