"""Rollouts of the dm_control grasp environment (`v2f.sim.suite`): `v2f sim rollout`.

The policies are the controller's (`v2f.control.policy`), with the same names: each decides its force from what the
camera measures at the start of the episode, through the same `measure_fruit` and `grasp_setpoint` as `v2f run`.
The scripted reference grasp (`v2f.control.scripted`) then holds the fruit at that force, or the arm stays home
where the policy refuses. `random` (uniform actions, to check an environment or seed a replay buffer) is the one
name that is not a grasp policy. Every episode is judged by `EpisodeChecks`, as the controller's are.
"""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np

from v2f.control.checks import EpisodeChecks
from v2f.control.controller import grasp_setpoint, measure_fruit
from v2f.control.episode import SLIP_THRESHOLD_M, fruit_truth
from v2f.control.policy import FAST, Policy, resolve_policy
from v2f.control.scripted import ScriptedGrasp
from v2f.errors import InputError
from v2f.model.setpoint import GraspEnvelopeConfig, SetPoint
from v2f.physics.slip import slip_margin
from v2f.robot.pads import PAD_FRICTION
from v2f.sim.backend import SimCamera
from v2f.sim.suite import ARM_JOINTS, EpisodeFruit, gripper_action
from v2f.vision.config import VisionConfig
from v2f.vision.measure import Measurement
from v2f.vision.segmenters import make_segmenter

ACTION_POLICIES = ("random",)  # not grasp policies: they choose actions, not a force


@dataclass
class EnvEpisode:
    """One episode's summary, its checks and its traces at the control rate."""

    episode: int
    fruit: EpisodeFruit
    policy: str
    setpoint: SetPoint | None  # the policy's decision (None for random actions)
    measurement: Measurement | None
    end: str  # "time limit", "damage", "fallen"; "refused" when the policy refused the fruit
    steps: int
    episode_return: float
    checks: EpisodeChecks | None = None
    time_s: list[float] = field(default_factory=list)
    load_cell_n: list[float] = field(default_factory=list)
    deformation_fraction: list[float] = field(default_factory=list)
    height_m: list[float] = field(default_factory=list)
    tcp_height_m: list[float] = field(default_factory=list)

    @property
    def hold_force_n(self) -> float | None:
        return self.setpoint.F_set_N if self.setpoint is not None and self.setpoint.feasible else None

    def row(self) -> dict:
        c = self.checks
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
            "success": bool(c and c.success),
        }


def check_policy(name: str) -> Policy | None:
    """The grasp policy `name` (None for random actions); refuses what the environment's scripted grasp cannot run."""
    if name in ACTION_POLICIES:
        return None
    policy = resolve_policy(name, also=ACTION_POLICIES)
    if policy.fast:
        raise InputError(
            f"--policy {name}: {FAST} sets the controller's motions (v2f run); the environment's scripted grasp "
            "lifts at its own rate"
        )
    if policy.refines_in_hand:
        raise InputError(
            f"--policy {name}: the in-hand refinement runs in the controller (v2f run); the environment's scripted "
            "grasp holds one force"
        )
    if policy.learned_dir is not None:
        raise InputError(
            f"--policy {name}: a learned policy steps the controller's planners (v2f run); the environment's "
            "scripted grasp would run in its place"
        )
    return policy


def _random_action(spec, rng: np.random.Generator, _step) -> np.ndarray:
    return rng.uniform(spec.minimum, spec.maximum, spec.shape)


def _stay_open(_step) -> np.ndarray:
    """A refused fruit: the arm stays home with the gripper open."""
    return np.append(np.zeros(ARM_JOINTS), gripper_action(0.0))


def env_checks(episode: EnvEpisode, envelope: GraspEnvelopeConfig) -> EpisodeChecks:
    """The episode judged like the controller's: the Coulomb margin of the held force, slip of the fruit against
    the pads while held, the fall, and damage (the pads' deformation against bioyield). "placed" here means lifted
    and held to the time limit."""
    fruit = episode.fruit
    truth = {"bioyield_force_N": fruit.bioyield_force_n, "bioyield_deformation_mm": fruit.bioyield_deformation_m * 1e3}
    if episode.setpoint is None and episode.end == "refused":
        return EpisodeChecks("refused", "perception failed", **truth)
    if episode.end == "refused":
        return EpisodeChecks("refused", episode.setpoint.reason, **truth)
    held = np.asarray(episode.load_cell_n)
    lifted = np.flatnonzero(np.asarray(episode.height_m) > 0.5 * SLIP_THRESHOLD_M)
    hold = float(np.median(held[lifted])) if lifted.size else 0.0
    margin = float(slip_margin(hold, fruit.mass_kg, envelope.friction_coefficient, envelope.max_acceleration_m_s2))
    # Slip: the fruit's height against the TCP's, from the first lifted step to the end.
    relative = np.asarray(episode.tcp_height_m) - np.asarray(episode.height_m)
    slip = float(np.abs(relative[lifted] - relative[lifted[0]]).max()) if lifted.size else 0.0
    peak = max(episode.deformation_fraction, default=0.0)
    damage, drop = peak >= 1.0, episode.end == "fallen"
    if episode.end == "fallen":
        outcome = "lost"
    elif episode.end == "time limit" and lifted.size and episode.height_m[-1] > 0.005:
        outcome = "placed"
    else:
        outcome = "aborted"
    return EpisodeChecks(
        outcome,
        episode.end,
        hold_force_N=hold,
        slip_margin=margin,
        coulomb_ok=margin >= 1.0,
        simulated_slip_mm=slip * 1e3,
        slip=slip > SLIP_THRESHOLD_M,
        drop=drop,
        peak_deformation_mm=peak * fruit.bioyield_deformation_m * 1e3,
        damage=damage,
        **truth,
        success=bool(outcome == "placed" and not damage and not drop and slip <= SLIP_THRESHOLD_M),
    )


def run_env_rollouts(
    env,
    policy_name: str,
    episodes: int,
    seed: int,
    model=None,
    metadata: dict | None = None,
    envelope: GraspEnvelopeConfig | None = None,
    vision: VisionConfig | None = None,
    progress: bool = False,
) -> list[EnvEpisode]:
    """`episodes` episodes of `env` under `policy_name`; `seed` (the env's own) also draws the random policy's
    actions. A grasp policy measures each fruit in the camera's first frame and predicts with `model`."""
    from tqdm import tqdm

    policy = check_policy(policy_name)
    envelope = envelope or GraspEnvelopeConfig(friction_coefficient=PAD_FRICTION)
    vision = vision or VisionConfig()
    segmenter = make_segmenter(vision) if policy is not None else None
    rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(11,)))
    task, dt = env.task, env.control_timestep()
    results = []
    spec = env.action_spec()
    for index in tqdm(range(episodes), desc="rollouts", unit="episode", disable=not progress):
        step = env.reset()
        setpoint = measurement = None
        end = ""
        if policy is None:
            act = partial(_random_action, spec, rng)
        else:
            camera = SimCamera(task.twin)
            try:
                measurement = measure_fruit(camera.observe(), vision, segmenter).measurement
            except InputError:
                end, act = "refused", _stay_open
            finally:
                camera.disconnect()
            if measurement is not None:
                truth = fruit_truth(task.twin) if policy.needs_truth else None
                setpoint = grasp_setpoint(
                    policy,
                    model,
                    policy.envelope_for(envelope),
                    metadata["eps_y_prior"],
                    measurement,
                    task.fruit.cultivar,
                    task.fruit.hydration,
                    truth,
                )
                if setpoint.feasible:
                    act = ScriptedGrasp(task.config, setpoint.F_set_N)
                else:
                    end, act = "refused", _stay_open
        episode = EnvEpisode(index, task.fruit, policy_name, setpoint, measurement, end, 0, 0.0)
        while not step.last():
            step = env.step(act(step))
            episode.steps += 1
            episode.episode_return += step.reward
            episode.time_s.append(episode.steps * dt)
            episode.load_cell_n.append(float(step.observation["load_cell_n"][0]))
            episode.deformation_fraction.append(task.deformation_fraction(env.physics))
            episode.height_m.append(float(step.observation["date_height_m"][0]))
            episode.tcp_height_m.append(float(step.observation["tcp_pos"][2]))
        episode.end = end or task.failure(env.physics) or "time limit"
        episode.checks = env_checks(episode, envelope)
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
        "success": sum(bool(r.checks and r.checks.success) for r in results),
        "damage": sum(bool(r.checks and r.checks.damage) for r in results),
        "fruits": [
            r.fruit.to_json()
            | {
                "hold_force_n": r.hold_force_n,
                "end": r.end,
                "measurement": r.measurement.to_json() if r.measurement else None,
                "setpoint": r.setpoint.to_json() if r.setpoint else None,
                "checks": r.checks.to_json() if r.checks else None,
            }
            for r in results
        ],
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


def rollout_config(env, policy: str, episodes: int, seed: int, model_dir, envelope) -> dict:
    """Everything that fixes the rollouts: one seed draws the fruits, the observation noise and random actions."""
    return {
        "policy": policy,
        "episodes": episodes,
        "seed": seed,
        "model": str(model_dir) if model_dir else None,
        "task": asdict(env.task.config),
        "scene": asdict(env.task.scene),
        "envelope": asdict(envelope) if envelope else None,
    }
