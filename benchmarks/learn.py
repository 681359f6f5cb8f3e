"""Learning benchmark: stable-baselines3 PPO on `v2f/DateGrasp-v0` for a fixed budget of environment steps, then
the trained policy, the scripted reference grasp and uniform random actions on the same held-out seeds.

    python benchmarks/learn.py [--steps 20000] [--episodes 10] [--json OUT.json]

Prints, per policy: mean return, the fraction of episodes that ended in damage, and the fraction that lifted the
fruit (at least the task's lift height above its rest, held by both pads, undamaged, at the episode's end), with the
training wall time. Training seeds the environment at 0; evaluation uses seeds 10000 + i, never trained on.
"""

from __future__ import annotations

import argparse
import json
import time
from types import SimpleNamespace

import numpy as np

from v2f.control.scripted import ScriptedGrasp
from v2f.sim.gymnasium_env import DateGraspEnv
from v2f.sim.suite import TOUCH_FORCE_N, GraspTaskConfig

EVAL_SEED = 10_000


def evaluate(env: DateGraspEnv, act, episodes: int) -> dict:
    returns, damaged, lifted = [], 0, 0
    config = env.task.config
    for i in range(episodes):
        obs, info = env.reset(seed=EVAL_SEED + i)
        policy = act()
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += reward
            done = terminated or truncated
        returns.append(total)
        damaged += info["failure"] == "damage"
        _, forces = env.physics.pad_contacts()
        held = min(forces) > TOUCH_FORCE_N
        lifted += info["failure"] is None and held and obs["date_height_m"][0] >= config.lift_height_m
    return {
        "mean_return": float(np.mean(returns)),
        "damage_rate": damaged / episodes,
        "lift_rate": lifted / episodes,
        "episodes": episodes,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="PPO's budget of environment steps")
    parser.add_argument("--episodes", type=int, default=10, help="held-out evaluation episodes per policy")
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()

    from stable_baselines3 import PPO

    task = GraspTaskConfig()  # 10 s episodes: 500 control steps, time for the scripted grasp to reach, close and lift
    env = DateGraspEnv(task)
    env.reset(seed=0)
    model = PPO("MultiInputPolicy", env, n_steps=1024, batch_size=256, seed=0, verbose=0, device="cpu")
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    train_s = time.perf_counter() - start

    rng = np.random.default_rng(0)
    policies = {
        "ppo": lambda: lambda obs: model.predict(obs, deterministic=True)[0],
        "scripted (hold 0.3 N)": lambda: _scripted(task, 0.3),
        "random": lambda: lambda obs: rng.uniform(-1.0, 1.0, 7),
    }
    figures = {"budget_steps": args.steps, "train_wall_s": round(train_s, 1), "policies": {}}
    for name, make in policies.items():
        figures["policies"][name] = evaluate(env, make, args.episodes)
    env.close()
    print(f"PPO: {args.steps} steps in {train_s:.0f} s ({args.steps / train_s:.0f} steps/s)")
    print(f"{'policy':24} {'mean return':>12} {'damage':>8} {'lifted':>8}")
    for name, row in figures["policies"].items():
        print(f"{name:24} {row['mean_return']:12.2f} {row['damage_rate']:8.2f} {row['lift_rate']:8.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(figures, f, indent=2)


def _scripted(task: GraspTaskConfig, hold_force_n: float):
    script = ScriptedGrasp(task, hold_force_n)
    return lambda obs: script(SimpleNamespace(observation=obs))


if __name__ == "__main__":
    main()
