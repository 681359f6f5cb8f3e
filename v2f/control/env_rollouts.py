"""Rollouts of the dm_control grasp environment (`v2f.sim.suite`) with a reference policy: `v2f sim rollout`.

Three policies: `v2f` (the scripted grasp holding at the V2F model's F_set for the fruit's size, cultivar and
hydration, or refusing like the controller), `fixed` (the scripted grasp at one force for every fruit: the
vision-blind baseline) and `random` (uniform actions, to check an environment or seed a replay buffer).
"""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np

from v2f.errors import InputError
from v2f.model.eps_prior import prior_eps_y
from v2f.model.features import fruit_row
from v2f.model.setpoint import GraspEnvelopeConfig, SetPoint, compute_setpoint
from v2f.physics.geometry import paper_volume, projected_area_m2
from v2f.sim.suite import ARM_JOINTS, EpisodeFruit, ScriptedGrasp, gripper_action

POLICIES = ("v2f", "fixed", "random")


@dataclass
class EnvEpisode:
    """One episode's summary and its traces at the control rate."""

    episode: int
    fruit: EpisodeFruit
    policy: str
    hold_force_n: float | None
    end: str  # "time limit", "damage", "fallen"; "refused" when the V2F envelope refused the fruit
    steps: int
    episode_return: float
    time_s: list[float] = field(default_factory=list)
    load_cell_n: list[float] = field(default_factory=list)
    deformation_fraction: list[float] = field(default_factory=list)
    height_m: list[float] = field(default_factory=list)

    def row(self) -> dict:
        return {
            "episode": self.episode,
            "cultivar": self.fruit.cultivar,
            "hydration": self.fruit.hydration,
            "fruit_seed": self.fruit.fruit_seed,
            "policy": self.policy,
            "hold_force_N": "" if self.hold_force_n is None else round(self.hold_force_n, 4),
            "bioyield_force_N": round(self.fruit.bioyield_force_n, 4),
            "end": self.end,
            "steps": self.steps,
            "return": round(self.episode_return, 3),
            "peak_deformation_over_bioyield": round(max(self.deformation_fraction, default=0.0), 3),
            "final_height_mm": round(self.height_m[-1] * 1e3, 2) if self.height_m else 0.0,
        }


def v2f_setpoint(model, metadata: dict, envelope: GraspEnvelopeConfig, fruit: EpisodeFruit) -> SetPoint:
    """F_set for the fruit from its size (what the vision pipeline measures on the cell) and its group."""
    width_cm, length_cm = fruit.width_m * 100, fruit.length_m * 100
    area_cm2 = float(projected_area_m2(fruit.width_m, fruit.length_m)) * 1e4
    row = fruit_row(
        fruit.cultivar,
        fruit.hydration,
        width_cm,
        length_cm,
        area_cm2,
        float(paper_volume(area_cm2, width_cm)),
        prior_eps_y(metadata["eps_y_prior"], fruit.cultivar, fruit.hydration),
    )
    return compute_setpoint(model, row, envelope, eps_y_from_prior=True)


def check_policy(policy: str, hold_force_n: float | None) -> None:
    if policy not in POLICIES:
        raise InputError(f"--policy {policy}: expected one of {', '.join(POLICIES)}")
    if policy == "fixed" and (hold_force_n is None or not hold_force_n > 0):
        raise InputError("--policy fixed: give the force to hold every fruit at with --hold-force N (> 0)")
    if policy != "fixed" and hold_force_n is not None:
        raise InputError(f"--hold-force: only --policy fixed holds one force; --policy {policy} does not take it")


def _random_action(spec, rng: np.random.Generator, _step) -> np.ndarray:
    return rng.uniform(spec.minimum, spec.maximum, spec.shape)


def _stay_open(_step) -> np.ndarray:
    """A refused fruit: the arm stays home with the gripper open."""
    return np.append(np.zeros(ARM_JOINTS), gripper_action(0.0))


def run_env_rollouts(
    env,
    policy: str,
    episodes: int,
    seed: int,
    hold_force_n: float | None = None,
    model=None,
    metadata: dict | None = None,
    envelope: GraspEnvelopeConfig | None = None,
    progress: bool = False,
) -> list[EnvEpisode]:
    """`episodes` episodes of `env` under `policy`; `seed` (the env's own) also draws the random policy's actions."""
    from tqdm import tqdm

    check_policy(policy, hold_force_n)
    rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(11,)))
    task, dt = env.task, env.control_timestep()
    results = []
    spec = env.action_spec()
    for index in tqdm(range(episodes), desc="rollouts", unit="episode", disable=not progress):
        step = env.reset()
        fruit = task.fruit
        force, end = None, None
        if policy == "random":
            act = partial(_random_action, spec, rng)
        else:
            force = hold_force_n
            if policy == "v2f":
                setpoint = v2f_setpoint(model, metadata, envelope, fruit)
                force = setpoint.F_set_N if setpoint.feasible else None
            if force is None:
                end, act = "refused", _stay_open
            else:
                act = ScriptedGrasp(task.config, force)
        episode = EnvEpisode(index, fruit, policy, force, end or "", 0, 0.0)
        while not step.last():
            step = env.step(act(step))
            episode.steps += 1
            episode.episode_return += step.reward
            episode.time_s.append(episode.steps * dt)
            episode.load_cell_n.append(float(step.observation["load_cell_n"][0]))
            episode.deformation_fraction.append(task.deformation_fraction(env.physics))
            episode.height_m.append(float(step.observation["date_height_m"][0]))
        episode.end = end or task.failure(env.physics) or "time limit"
        results.append(episode)
    return results


def episodes_csv(results: list[EnvEpisode]) -> str:
    buffer = io.StringIO()
    rows = [r.row() for r in results]
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def summary(results: list[EnvEpisode]) -> dict:
    returns = np.array([r.episode_return for r in results])
    ends = [r.end for r in results]
    return {
        "episodes": len(results),
        "mean_return": float(returns.mean()),
        "ends": {end: ends.count(end) for end in sorted(set(ends))},
        "fruits": [r.fruit.to_json() | {"hold_force_n": r.hold_force_n, "end": r.end} for r in results],
    }


def plot_env_rollouts(results: list[EnvEpisode], path) -> None:
    """Load cell, deformation over bioyield and lift height against time, one line per episode."""
    from v2f.plots import plt, save_figure

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for r in results:
        label = f"{r.episode}: {r.fruit.cultivar}/{r.fruit.hydration} ({r.end})"
        axes[0].plot(r.time_s, r.load_cell_n, lw=0.9, label=label)
        axes[1].plot(r.time_s, r.deformation_fraction, lw=0.9)
        axes[2].plot(r.time_s, np.asarray(r.height_m) * 1e3, lw=0.9)
    axes[0].set_ylabel("load cell (N)")
    axes[0].legend(fontsize=7, loc="upper left")
    axes[1].axhline(1.0, color="tab:red", ls="--", lw=0.8)
    axes[1].text(0.0, 1.0, "bioyield", color="tab:red", fontsize=7, va="bottom")
    axes[1].set_ylabel("deformation / bioyield")
    axes[2].set_ylabel("fruit lift (mm)")
    axes[2].set_xlabel("simulated time (s)")
    save_figure(fig, path)


def rollout_config(env, policy: str, episodes: int, seed: int, hold_force_n, model_dir, envelope) -> dict:
    """Everything that fixes the rollouts: one seed draws the fruits, the observation noise and random actions."""
    return {
        "policy": policy,
        "episodes": episodes,
        "seed": seed,
        "hold_force_n": hold_force_n,
        "model": str(model_dir) if model_dir else None,
        "task": asdict(env.task.config),
        "scene": asdict(env.task.scene),
        "envelope": asdict(envelope) if envelope else None,
    }
