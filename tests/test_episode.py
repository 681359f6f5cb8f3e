"""The controller on the sim backend: the backend contract, an episode per cultivar, slip and damage checks that
fire, determinism and replay."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from backend_contract import ALL_CHECKS

from v2f.control.episode import EpisodeConfig, run_episode
from v2f.control.policy import resolve_policy
from v2f.control.runs import replay, save_run
from v2f.errors import InputError
from v2f.model.v2f_model import V2FModel
from v2f.physics.slip import coulomb_min_grip_force_n
from v2f.sim.backend import SimWorld, sim_robot
from v2f.sim.snapshot import make_twin


@pytest.mark.parametrize("check", ALL_CHECKS, ids=[c.__name__ for c in ALL_CHECKS])
def test_sim_backend_honours_the_contract(check):
    world = SimWorld(make_twin(EpisodeConfig().scene, "Barhi", "Normal", 0))
    robot = sim_robot(world)
    robot.connect()
    check(robot)
    robot.disconnect()


# A Normal Sagai is the softest date: with only a camera's sizes, its lower-bound F_y leaves no force above the slip
# floor for most fruits (refused; the refusal test below), so the Sagai whose grip is checked here is a Dried one.
@pytest.mark.parametrize(("cultivar", "hydration"), [("Ajwa", "Normal"), ("Barhi", "Normal"), ("Sagai", "Dried")])
def test_an_episode_per_cultivar_succeeds(small_model, cultivar, hydration):
    config = EpisodeConfig(cultivar=cultivar, hydration=hydration, seed=3)
    result = run_episode(config, *small_model, rescan_deformed=False)
    c = result.checks
    assert result.log.outcome == "placed", result.log.events
    assert c.success and not c.slip and not c.damage and c.slip_margin > 1.0
    # The closing loop stops near the set-point: within one POS count's force (bounded overshoot).
    assert abs(result.log.hold_force_n - result.log.setpoint.F_set_N) < 0.1
    assert 0 < c.residual_mm < c.bioyield_deformation_mm


def test_half_the_coulomb_minimum_slips(small_model):
    base = EpisodeConfig(cultivar="Ajwa", seed=3)
    twin = make_twin(base.scene, "Ajwa", "Normal", 3)
    minimum = float(
        coulomb_min_grip_force_n(twin.date.sample.mass_kg, base.scene.pad_friction, base.envelope.max_acceleration_m_s2)
    )
    config = replace(base, controller=replace(base.controller, force_override_n=0.5 * minimum))
    result = run_episode(config, *small_model, rescan_deformed=False)
    assert result.checks.slip_margin < 1.0 and not result.checks.coulomb_ok
    assert result.checks.slip and not result.checks.success


def test_far_above_bioyield_fires_the_damage_check(small_model):
    base = EpisodeConfig(cultivar="Barhi", seed=3)
    config = replace(base, controller=replace(base.controller, force_override_n=3.0, hard_force_limit_n=20.0))
    result = run_episode(config, *small_model, rescan_deformed=False)
    assert result.checks.damage and result.checks.bioyield_margin < 1.0 and not result.checks.success


def test_over_force_opens_the_gripper_and_reports(small_model):
    base = EpisodeConfig(cultivar="Barhi", seed=3)
    config = replace(base, controller=replace(base.controller, force_override_n=3.0, hard_force_limit_n=0.5))
    result = run_episode(config, *small_model, rescan_deformed=False)
    assert result.log.outcome == "aborted" and "over-force" in result.log.reason
    assert result.world.samples[-1].contact_force_n == (0.0, 0.0)  # opened: nothing is squeezed


def test_refused_envelope_does_not_grasp(small_model):
    base = EpisodeConfig(cultivar="Sagai", seed=3)
    config = replace(base, envelope=replace(base.envelope, slip_margin_required=10.0))
    # Under `v2f` (the default probes such a fruit in hand: tests/test_in_hand.py).
    result = run_episode(config, *small_model, policy=resolve_policy("v2f"), rescan_deformed=False)
    assert result.log.outcome == "refused" and "infeasible envelope" in result.log.reason
    assert max(max(s.contact_force_n) for s in result.world.samples) == 0.0


def test_same_seed_same_episode_and_replay(small_model, tmp_path):
    from v2f.model.artifacts import save_model

    config = EpisodeConfig(cultivar="Barhi", seed=5)
    first = run_episode(config, *small_model, rescan_deformed=False)
    second = run_episode(config, *small_model, rescan_deformed=False)
    assert len(first.world.samples) == len(second.world.samples)
    assert all(np.array_equal(a.state, b.state) for a, b in zip(first.world.samples, second.world.samples, strict=True))
    assert first.checks == second.checks
    save_model(small_model[0], tmp_path / "model", small_model[1])
    full = run_episode(config, *small_model)
    save_run(full, tmp_path / "model", tmp_path / "run", recording=False)
    identical, message = replay(tmp_path / "run")
    assert identical, message


def test_no_date_detected_aborts_before_moving(small_model):
    base = EpisodeConfig(cultivar="Ajwa", seed=3)
    blind = replace(base, vision=replace(base.vision, saturation_min=1.1, darkness_max=0.0))
    result = run_episode(blind, *small_model, rescan_deformed=False)
    assert result.log.outcome == "aborted" and "no date found" in result.log.reason
    assert "approach" not in result.log.phase_times_s


def test_force_not_reached_opens_and_aborts(small_model):
    base = EpisodeConfig(cultivar="Ajwa", seed=3)
    hurried = replace(base, controller=replace(base.controller, close_timeout_s=0.3))
    result = run_episode(hurried, *small_model, rescan_deformed=False)
    assert result.log.outcome == "aborted" and "not reached" in result.log.reason
    assert result.world.samples[-1].gripper_width_m > result.log.measurement.Y0_cm / 100


def test_the_least_force_policy_holds_at_its_floor_never_below(small_model):
    config = EpisodeConfig(cultivar="Barhi", hydration="Dried", seed=3)  # stiff: one count adds the most force
    result = run_episode(config, *small_model, policy=resolve_policy("v2f-least"), rescan_deformed=False)
    floor = config.envelope.slip_margin_required * result.log.setpoint.F_slip_N
    assert result.log.setpoint.F_set_N == pytest.approx(floor, rel=1e-12)
    assert result.log.outcome == "placed" and result.checks.success, result.log.events
    assert floor <= result.log.hold_force_n < floor + 0.15  # at most one count's force above it
    assert result.log.hold_force_n < 0.5 * result.log.setpoint.F_y_N


def test_in_hand_evidence_of_a_stiffer_fruit_releases_it(small_model):
    # Pads calibrated 10 % softer than the twin's: more of the closing is put down to them, the fruit reads stiffer,
    # its F_y lower (F_y ~ E*^-2), and at a slip margin of 3 no force is left between the floor and 0.9 x F_y.
    base = EpisodeConfig(cultivar="Ajwa", seed=3)
    config = replace(
        base,
        controller=replace(base.controller, pads="450"),
        envelope=replace(base.envelope, slip_margin_required=3.0),
    )
    result = run_episode(config, *small_model, policy=resolve_policy("v2f-refine"), rescan_deformed=False)
    refined, setpoint = result.log.refinement, result.log.setpoint
    assert setpoint.feasible and result.log.outcome == "released" and "in-hand refinement" in result.log.reason
    assert config.envelope.safety_factor * refined.F_y_lower_N < 3.0 * setpoint.F_slip_N < setpoint.F_set_N
    assert result.world.samples[-1].contact_force_n == (0.0, 0.0)  # opened


def test_a_policy_percentile_reaches_the_controller(small_model):
    config = EpisodeConfig(cultivar="Sagai", seed=3)
    default = run_episode(config, *small_model, policy=resolve_policy("v2f-least"), rescan_deformed=False)
    bolder = run_episode(config, *small_model, policy=resolve_policy("v2f-least:p50"), rescan_deformed=False)
    assert default.log.setpoint.envelope["lower_bound_percentile"] == 5.0
    assert bolder.log.setpoint.envelope["lower_bound_percentile"] == 50.0
    assert bolder.log.setpoint.F_y_lower_N > 1.5 * default.log.setpoint.F_y_lower_N


def test_the_refinement_refuses_a_model_without_a_stiffness_spread(small_model):
    # The paper-faithful model has no held-out log E* spread to update: refused before anything moves.
    with pytest.raises(InputError, match=r"needs V2F \(proposed\)"):
        run_episode(
            EpisodeConfig(cultivar="Ajwa", seed=3),
            V2FModel(),
            small_model[1],
            policy=resolve_policy("v2f-refine"),
            rescan_deformed=False,
        )
