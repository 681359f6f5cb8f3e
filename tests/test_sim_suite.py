"""The twin as a dm_control environment: dm_env's own contract, then its behaviour against independent truth."""

from __future__ import annotations

import csv
import json
import unittest
from types import SimpleNamespace

import numpy as np
import pytest
from dm_env import test_utils

from tests.sim_fixtures import pad_contact
from v2f.cli import main
from v2f.control.env_rollouts import run_env_rollouts
from v2f.control.episode import EpisodeConfig, run_episode
from v2f.control.policy import resolve_policy
from v2f.control.scripted import ScriptedGrasp
from v2f.errors import InputError
from v2f.lab.sampling import draw_fruit, material_of, sample_rng
from v2f.model.setpoint import GraspEnvelopeConfig
from v2f.physics.fruit import FruitBody
from v2f.physics.slip import coulomb_min_grip_force_n
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.ur10e import dh_forward_kinematics
from v2f.sim.suite import GraspTaskConfig, load

SHORT = GraspTaskConfig(time_limit_s=0.2)


class GraspEnvironmentContract(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's conformance checks: specs, FIRST/MID/LAST ordering, resets, across episode ends."""

    def make_object_under_test(self):
        return load(SHORT, seed=0)

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(25):  # more than one 10-step episode
            yield rng.uniform(-1.0, 1.0, 7)


def _twin_view(env) -> SimpleNamespace:
    physics = env.physics
    return SimpleNamespace(model=physics.model.ptr, data=physics.data.ptr, ids=physics.ids)


def _truth_deformation_fraction(env, fruit_seed: int, cultivar: str, hydration: str) -> float:
    """Pad penetrations read straight off MuJoCo's contacts, over the bioyield deformation of the fruit redrawn from
    its seed with the lab's own sampler."""
    twin = _twin_view(env)
    penetration = pad_contact(twin, 0)[1] + pad_contact(twin, 1)[1]
    sample = draw_fruit(sample_rng(fruit_seed, 0), cultivar, hydration)
    fruit = FruitBody(sample.width_m, sample.length_m, material_of([sample]))
    return penetration / float(fruit.bioyield_deformation_m[0])


def _oracle_hold_force(fruit, friction: float = 0.5) -> float:
    """Three times the Coulomb minimum, never above half the fruit's bioyield force."""
    return min(3 * float(coulomb_min_grip_force_n(fruit.mass_kg, friction)), 0.5 * fruit.bioyield_force_n)


@pytest.mark.parametrize("cultivar", ["Ajwa", "Sagai"])
def test_scripted_grasp_lifts_the_date_without_damage(cultivar):
    config = GraspTaskConfig(cultivars=(cultivar,), hydrations=("Normal",), time_limit_s=8.0)
    env = load(config, seed=3)
    step = env.reset()
    fruit = env.task.fruit
    policy = ScriptedGrasp(config, _oracle_hold_force(fruit), lift_m=0.04)
    rewards, fractions = [], []
    while not step.last():
        step = env.step(policy(step))
        rewards.append(step.reward)
        fractions.append(_truth_deformation_fraction(env, fruit.fruit_seed, cultivar, "Normal"))
    assert step.discount == 1.0  # the time limit, not damage or a fall, ended it
    assert policy.phase == "hold"
    # Lifted 40 mm with the pads: the fruit did not slip (no more than 2 mm) and was never pressed to bioyield.
    assert step.observation["date_height_m"][0] == pytest.approx(0.04, abs=0.002)
    assert max(fractions) < config.gentle_fraction
    # Held by both pads, lifted past lift_height_m, below the gentle deformation: the full reward for the last second.
    assert min(rewards[-50:]) > 0.95
    # The hold respects Coulomb: two pads at mu 0.5 carry the fruit's weight.
    assert 2 * 0.5 * step.observation["load_cell_n"][0] >= fruit.mass_kg * 9.80665


def test_squeezing_to_bioyield_ends_the_episode_with_no_reward():
    config = GraspTaskConfig(cultivars=("Sagai",), hydrations=("Normal",), time_limit_s=8.0, load_cell_noise_n=0.0)
    env = load(config, seed=1)
    step = env.reset()
    fruit = env.task.fruit
    policy = ScriptedGrasp(config, hold_force_n=np.inf)  # never satisfied: closes until something gives
    fractions, steps = [], 0
    while not step.last():
        step = env.step(policy(step))
        steps += 1
        fractions.append(_truth_deformation_fraction(env, fruit.fruit_seed, "Sagai", "Normal"))
    assert steps < round(config.time_limit_s / config.control_timestep_s)
    assert step.discount == 0.0 and step.reward == 0.0
    assert policy.phase == "close"
    # It ended on the first step whose plate-to-plate deformation reached bioyield.
    assert fractions[-1] >= 1.0 and max(fractions[:-1]) < 1.0


def test_observations_agree_with_the_controllers_kinematics_and_the_sensors():
    env = load(GraspTaskConfig(load_cell_noise_n=0.0), seed=2)
    step = env.reset()
    rest_cell = float(env.physics.data.sensordata[env.physics.ids.load_cell_adr[0] + 2])
    rng = np.random.default_rng(5)
    for _ in range(15):
        step = env.step(rng.uniform(-1, 1, 7))
    obs, physics = step.observation, env.physics
    # TCP from UR's DH parameters (what getActualTCPPose reports) against MuJoCo's tcp site, base frame.
    flange = dh_forward_kinematics(obs["arm_qpos"])
    tcp = flange[:3, 3] + flange[:3, :3] @ np.asarray(TOOL_OFFSET_M)
    np.testing.assert_allclose(obs["tcp_pos"], tcp, atol=1e-6)
    # The fruit offset in the TCP frame maps back onto the date body's world position.
    world = tcp + flange[:3, :3] @ obs["tcp_to_date"] + np.asarray(env.task.scene.robot_base_m)
    np.testing.assert_allclose(world, physics.data.xpos[physics.ids.date_body], atol=1e-6)
    cell = float(physics.data.sensordata[physics.ids.load_cell_adr[0] + 2])
    # Tared at reset, no noise (the rest reading itself moves by the solver's warm start, under a millinewton).
    assert obs["load_cell_n"][0] == pytest.approx(cell - rest_cell, abs=1e-3)
    assert obs["fruit_size_m"][0] == pytest.approx(env.task.fruit.width_m)


@pytest.mark.slow  # several whole episodes
def test_the_seed_fixes_every_fruit_and_every_observation():
    def rollout(seed, time_limit_s=0.1):
        env = load(GraspTaskConfig(time_limit_s=time_limit_s), seed=seed)
        rng = np.random.default_rng(0)
        fruits, trace = [], []
        for _ in range(3):
            step = env.reset()
            fruits.append(env.task.fruit.to_json())
            while not step.last():
                step = env.step(rng.uniform(-1, 1, 7))
                trace.append(np.concatenate([v.ravel() for v in step.observation.values()]))
        return fruits, np.array(trace)

    fruits_a, trace_a = rollout(4)
    fruits_b, trace_b = rollout(4)
    assert fruits_a == fruits_b
    np.testing.assert_array_equal(trace_a, trace_b)
    fruits_c, _ = rollout(5)
    assert fruits_c != fruits_a
    # Longer episodes draw more noise, yet meet the same fruits: policies compared at one seed see the same fruits.
    fruits_d, _ = rollout(4, time_limit_s=0.3)
    assert fruits_d == fruits_a


def test_pixels_are_the_twins_left_camera():
    from v2f.sim.render import StereoRenderer
    from v2f.sim.scene import CAMERAS

    env = load(GraspTaskConfig(pixels=True, pixel_width=672, pixel_height=376), seed=0)
    step = env.reset()
    with StereoRenderer(SimpleNamespace(**vars(_twin_view(env)), config=env.task.scene)) as renderer:
        reference = renderer.rgb(CAMERAS[0])
    assert step.observation["pixels"].shape == reference.shape
    assert np.abs(step.observation["pixels"].astype(int) - reference).mean() < 1.0


def test_a_bad_task_config_is_a_clear_error():
    with pytest.raises(InputError, match="cultivars"):
        load(GraspTaskConfig(cultivars=("Medjool",)))
    with pytest.raises(InputError, match="control_timestep_s"):
        load(GraspTaskConfig(control_timestep_s=0.0001))


@pytest.mark.slow  # several whole episodes
def test_rollout_command_writes_its_run_directory(tmp_path, capsys, small_model_dir):
    out = tmp_path / "rollouts"
    argv = ["sim", "rollout", "--policy", "fixed:0.3", "--model", str(small_model_dir), "--episodes", "2"]
    argv += ["--seed", "1", "--out", str(out), "--set", "task.time_limit_s=0.5"]
    assert main(argv) == 0
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    results = json.loads((out / "results.json").read_text())
    assert [r["episode"] for r in rows] == ["0", "1"]
    assert all(r["end"] == "time limit" and r["steps"] == "25" for r in rows)
    assert results["config"]["seed"] == 1 and results["config"]["task"]["time_limit_s"] == 0.5
    assert [r["fruit_seed"] for r in rows] == [str(f["fruit_seed"]) for f in results["summary"]["fruits"]]
    assert (out / "rollouts.png").read_bytes()[:4] == b"\x89PNG"
    # The same seed draws the same fruits.
    assert main([*argv[:-4], "--out", str(tmp_path / "again"), *argv[-2:]]) == 0
    assert (tmp_path / "again" / "episodes.csv").read_text() == (out / "episodes.csv").read_text()


def test_rollout_command_refuses_a_learned_policy_the_scripted_grasp_would_replace(tmp_path, capsys):
    (tmp_path / "bc").mkdir()
    (tmp_path / "bc" / "metadata.json").write_text("{}")
    assert main(["sim", "rollout", "--out", str(tmp_path / "never"), "--policy", f"learned:{tmp_path / 'bc'}"]) == 2
    assert "steps the controller's planners" in capsys.readouterr().err and not (tmp_path / "never").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--policy", "fixed"], "unknown policy 'fixed'"),
        (["--policy", "fixed:-1"], "fixed:<N> needs a force"),
        (["--policy", "v2f-refine"], "in-hand refinement runs in the controller"),
        (["--policy", "greedy"], "learned:<DIR>, random"),
        (["--policy", "learned:."], "not a learned policy's directory"),
        (["--policy", "random", "--set", "task.cultivars=Medjool"], "cultivars"),
        (["--policy", "random", "--set", "task.bogus=1"], "expected KEY=VALUE"),
        (["--policy", "random", "--episodes", "0"], "expected a whole number in [1, 100000]"),
    ],
)
def test_rollout_command_rejects_bad_input_leaving_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "never"
    assert main(["sim", "rollout", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_the_v2f_policy_sets_the_same_force_as_v2f_run_from_the_same_camera_frame(small_model):
    model, metadata = small_model
    config = GraspTaskConfig(cultivars=("Ajwa",), hydrations=("Normal",), time_limit_s=6.0)
    env = load(config, seed=0)
    envelope = GraspEnvelopeConfig(friction_coefficient=0.5)
    (held,) = run_env_rollouts(env, "v2f", 1, 0, model=model, metadata=metadata, envelope=envelope)
    # The controller on the sim backend, on the same fruit: the same measurement, hence the same F_set.
    run = run_episode(
        EpisodeConfig("Ajwa", "Normal", held.fruit.fruit_seed),
        model,
        metadata,
        rescan_deformed=False,
        policy=resolve_policy("v2f"),
    )
    assert held.measurement.to_json() == run.log.measurement.to_json()
    assert held.setpoint.feasible and held.hold_force_n == run.log.setpoint.F_set_N
    assert held.end == "time limit" and held.height_m[-1] > 0.035
    assert held.setpoint.F_set_N <= max(held.load_cell_n) < held.setpoint.F_y_N  # closed to F_set, under F_y
    assert held.checks.success and not held.checks.damage and held.checks.coulomb_ok
    # A safety factor that leaves no room above the Coulomb minimum: the envelope refuses, the gripper stays open.
    timid = GraspEnvelopeConfig(friction_coefficient=0.5, safety_factor=0.01)
    (refused,) = run_env_rollouts(env, "v2f", 1, 0, model=model, metadata=metadata, envelope=timid)
    assert refused.end == "refused" and refused.hold_force_n is None and refused.checks.outcome == "refused"
    assert max(refused.deformation_fraction) == 0.0 and refused.height_m[-1] == pytest.approx(0.0, abs=1e-3)


def test_env_checks_judge_a_crushing_grasp_as_damage(small_model):
    model, metadata = small_model
    config = GraspTaskConfig(cultivars=("Sagai",), hydrations=("Normal",), time_limit_s=6.0)
    (crushed,) = run_env_rollouts(load(config, seed=0), "fixed:15", 1, 0, model=model, metadata=metadata)
    assert crushed.end == "damage" and crushed.checks.damage and not crushed.checks.success
