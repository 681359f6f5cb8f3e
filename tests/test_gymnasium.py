"""The grasp task under the ecosystem's own checkers: Gymnasium's and stable-baselines3's `check_env` on the native
environment, Gymnasium's on shimmy's dm_env bridge; every warning is an error."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from v2f.sim.gymnasium_env import ENV_ID, DateGraspEnv
from v2f.sim.suite import load


@pytest.fixture(scope="module")
def env():
    env = gymnasium.make(ENV_ID, render_mode="rgb_array")
    yield env
    env.close()


def test_the_native_environment_passes_gymnasiums_checker_without_a_warning(env):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_the_native_environment_passes_stable_baselines3s_checker(env):
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3.check_env(env.unwrapped, warn=True)


def test_shimmys_bridge_of_the_dm_env_task_passes_gymnasiums_checker():
    """shimmy reseeds a dm_env task by replacing `task._random`: the task's fruit stream must follow."""
    shimmy = pytest.importorskip("shimmy")
    bridge_id = "v2f-test/DateGraspShimmy-v0"
    if bridge_id not in gymnasium.registry:
        gymnasium.register(
            bridge_id, lambda render_mode=None: shimmy.DmControlCompatibilityV0(load(seed=0), render_mode=render_mode)
        )
    env = gymnasium.make(bridge_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_reset_with_a_seed_reproduces_the_fruit_and_the_first_steps(env):
    action = np.zeros(7, np.float32)
    action[6] = 1.0  # close the gripper: the firmware, contact and noise all take part

    def episode(seed: int):
        obs, info = env.reset(seed=seed)
        trace = [obs]
        for _ in range(5):
            obs, reward, *_ = env.step(action)
            trace.append(obs | {"reward": np.array([reward])})
        return info["fruit"], trace

    fruit_a, trace_a = episode(123)
    fruit_b, trace_b = episode(123)
    fruit_c, _ = episode(124)
    assert fruit_a == fruit_b and fruit_a != fruit_c
    for a, b in zip(trace_a, trace_b, strict=True):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    frame = env.render()
    assert frame.shape == (*env.unwrapped.render_size, 3) and frame.dtype == np.uint8 and frame.std() > 5


def test_observations_lie_in_their_bounds_and_the_time_limit_truncates():
    env = DateGraspEnv()
    env.reset(seed=5)
    steps = round(env.task.config.time_limit_s / env.task.config.control_timestep_s)
    taken, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        obs, _, terminated, truncated, _ = env.step(np.zeros(7, np.float32))
        assert env.observation_space.contains(obs)
        taken += 1
    assert truncated and not terminated and taken == steps  # an arm at rest neither damages nor drops the fruit
    env.close()
