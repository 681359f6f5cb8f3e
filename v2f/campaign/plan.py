"""A campaign's configuration and its rollouts: a deterministic list, each with its own id and seed.

The campaign is paired: a fruit (its seed and its randomisation) depends only on its cell (cultivar, hydration) and
its index k, so every policy, safety factor and misstated assumption meets exactly the same fruits and noise.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from v2f.control.policy import resolve_policy
from v2f.errors import InputError
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES, check_group
from v2f.model.setpoint import GraspEnvelopeConfig
from v2f.robot.pads import DEFAULT_PADS, pad_rig
from v2f.robot.ur10e import CELL_PRESETS, DEFAULT_CELL, DEFAULT_HOME, HOME_POSES

_ASSUMPTION = re.compile(r"^(friction|density)([+-]\d+(?:\.\d+)?)%$")


# The plan is built in memory, one row per rollout, and its results read back whole: a million rollouts (weeks on
# one machine) is far past any campaign here, and still a bounded size.
MAX_ROLLOUTS = 1_000_000


@dataclass(frozen=True)
class CampaignConfig:
    name: str = "campaign"
    seed: int = 0
    cultivars: tuple[str, ...] = CULTIVARS
    hydrations: tuple[str, ...] = HYDRATION_STATES
    fruits_per_cell: int = 10
    safety_factors: tuple[float, ...] = (0.9,)
    policies: tuple[str, ...] = ("v2f",)  # v2f.control.policy names
    pads: tuple[str, ...] = (DEFAULT_PADS,)  # the rigs (v2f.robot.pads), each meeting the same fruits
    # The cells' motion limits (CELL_PRESETS: collaborative, fenced) and home poses (HOME_POSES: near, far), each
    # meeting the same fruits.
    cells: tuple[str, ...] = (DEFAULT_CELL,)
    homes: tuple[str, ...] = (DEFAULT_HOME,)
    # The envelope's assumptions against the twin's truth: "none", or "friction-30%", "density+15%", ... (only the
    # policies that use the envelope run under a misstated one)
    assumption_errors: tuple[str, ...] = ("none",)
    # Domain randomisation: uniform ranges (low, high).
    friction_range: tuple[float, float] = (0.4, 0.6)
    mass_scale_range: tuple[float, float] = (0.9, 1.1)
    stiffness_scale_range: tuple[float, float] = (0.85, 1.15)
    camera_jitter_m: float = 0.005
    recordings: bool = False  # per rollout, a run directory with its .rrd and recording.npz/json (large)
    episode_overrides: tuple[str, ...] = field(default_factory=tuple)  # SECTION.KEY=VALUE for every episode

    @classmethod
    def from_toml(cls, path: Path) -> CampaignConfig:
        from v2f.config import build_config, read_toml_table

        return build_config(cls, read_toml_table(path, "campaign", required=True), None, str(path))

    def __post_init__(self) -> None:
        source = "campaign"
        # The name becomes runs/NAME: a plain name, so the run directory stays inside runs/.
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}", self.name):
            raise InputError(
                f"{source}: name {self.name!r} must be a plain name (letters, digits, '.', '_', '-'; no path)"
            )
        # The axes are sets: an empty one plans no rollout, a repeated value two rollouts of one id.
        axes = ("cultivars", "hydrations", "safety_factors", "policies", "assumption_errors", "pads", "cells", "homes")
        for axis in axes:
            values = list(getattr(self, axis))
            if not values:
                raise InputError(f"{source}: {axis} is empty: it needs at least one value")
            if len(set(values)) != len(values):
                repeated = sorted({str(v) for v in values if values.count(v) > 1})
                raise InputError(f"{source}: {axis} repeats {', '.join(repeated)}: each value once")
        if len({f"{s:g}" for s in self.safety_factors}) != len(self.safety_factors):
            raise InputError(f"{source}: safety_factors {list(self.safety_factors)} print alike in rollout ids")
        for c, h in itertools.product(self.cultivars, self.hydrations):
            check_group(c, h, source)
        if self.fruits_per_cell < 1:
            raise InputError(f"{source}: fruits_per_cell must be at least 1")
        size = (
            self.fruits_per_cell
            * len(self.cultivars)
            * len(self.hydrations)
            * len(self.pads)
            * len(self.cells)
            * len(self.homes)
            * len(self.policies)
            * len(self.safety_factors)
            * len(self.assumption_errors)
        )
        if size > MAX_ROLLOUTS:
            raise InputError(
                f"{source}: {size} rollouts is more than a campaign holds ({MAX_ROLLOUTS}); split it into campaigns"
            )
        for axis, known in (("cells", CELL_PRESETS), ("homes", HOME_POSES)):
            unknown = [v for v in getattr(self, axis) if v not in known]
            if unknown:
                raise InputError(f"{source}: {axis}: unknown {', '.join(map(repr, unknown))}; expected {list(known)}")
        rigs = [pad_rig(text, f"{source}: pads").name for text in self.pads]
        if len(set(rigs)) != len(rigs):
            raise InputError(f"{source}: pads {list(self.pads)} repeat a rig")
        for lo, hi in (self.friction_range, self.mass_scale_range, self.stiffness_scale_range):
            if not 0 < lo <= hi:
                raise InputError(f"{source}: randomisation ranges must be (low, high) with 0 < low <= high")
        for name in self.policies:
            resolve_policy(name, source)
        labels = [policy_label(name) for name in self.policies]
        if len(set(labels)) != len(labels):
            raise InputError(f"{source}: policies {list(self.policies)} repeat a name (learned policies by directory)")
        for error in self.assumption_errors:
            assumption_error(error, source)
        # Every rollout's envelope before the first one runs: each safety factor at both ends of the friction range.
        from v2f.model.setpoint import GraspEnvelopeConfig

        for safety, friction in itertools.product(self.safety_factors, self.friction_range):
            GraspEnvelopeConfig(safety_factor=safety, friction_coefficient=friction)


def assumption_error(text: str, source: str = "campaign") -> tuple[str, float]:
    """("friction" | "density", relative error) of an assumption_errors entry; ("none", 0) for the truth."""
    if text == "none":
        return "none", 0.0
    match = _ASSUMPTION.fullmatch(text)
    if not match or not -100 < float(match.group(2)) < 1000:
        raise InputError(
            f"{source}: assumption_errors entry {text!r}: expected none, friction+N% or density+N% (N > -100)"
        )
    return match.group(1), float(match.group(2)) / 100.0


@dataclass(frozen=True)
class Rollout:
    rollout_id: str
    seed: int
    cultivar: str
    hydration: str
    k: int  # the fruit's index in its cell
    policy: str
    safety_factor: float
    assumption_error: str
    friction: float
    mass_scale: float
    stiffness_scale: float
    pads: str = DEFAULT_PADS
    cell: str = DEFAULT_CELL
    home: str = DEFAULT_HOME

    def overrides(self, campaign: CampaignConfig) -> list[str]:
        quantity, error = assumption_error(self.assumption_error)
        friction = self.friction * (1.0 + error) if quantity == "friction" else self.friction
        density = GraspEnvelopeConfig().density_g_cm3 * ((1.0 + error) if quantity == "density" else 1.0)
        return [
            *campaign.episode_overrides,
            f"scene.pad_friction={self.friction}",
            f"scene.density_scale={self.mass_scale}",
            f"scene.stiffness_scale={self.stiffness_scale}",
            f"scene.camera_jitter_m={campaign.camera_jitter_m}",
            f"scene.pads={self.pads}",
            f"controller.cell={self.cell}",
            f"controller.home_q={','.join(repr(float(v)) for v in HOME_POSES[self.home])}",
            # The envelope's assumptions: the twin's truth unless this rollout misstates one.
            f"envelope.friction_coefficient={friction:.6g}",
            f"envelope.density_g_cm3={density:.6g}",
            f"envelope.safety_factor={self.safety_factor}",
        ]


def fruit_rng(seed: int, cultivar: str, hydration: str, k: int) -> np.random.Generator:
    """The stream of fruit k of a cell: the same whatever the campaign's other axes or its list of cells."""
    key = (CULTIVARS.index(cultivar), HYDRATION_STATES.index(hydration), k)
    return np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=key))


def policy_label(policy: str) -> str:
    """The policy as a rollout id (a directory name) spells it: a learned policy by its directory's name."""
    base, _, directory = policy.partition("learned:")
    return f"learned-{Path(directory).name}" if not base and directory else policy


def plan(campaign: CampaignConfig) -> list[Rollout]:
    """Every rollout of the campaign, in a fixed order: fruit k of every cell before fruit k + 1, each fruit under
    every policy, safety factor and assumption error, so a partial run (`--limit`) is a paired, balanced sample."""
    rollouts = []
    for k in range(campaign.fruits_per_cell):
        for cultivar, hydration in itertools.product(campaign.cultivars, campaign.hydrations):
            rng = fruit_rng(campaign.seed, cultivar, hydration, k)
            seed = int(rng.integers(0, 2**31 - 1))
            friction = round(float(rng.uniform(*campaign.friction_range)), 4)
            mass_scale = round(float(rng.uniform(*campaign.mass_scale_range)), 4)
            stiffness_scale = round(float(rng.uniform(*campaign.stiffness_scale_range)), 4)
            for pads, cell, home, policy, safety, error in itertools.product(
                campaign.pads,
                campaign.cells,
                campaign.homes,
                campaign.policies,
                campaign.safety_factors,
                campaign.assumption_errors,
            ):
                if error != "none" and not resolve_policy(policy).uses_envelope:
                    continue  # a misstated envelope cannot change a vision-blind force or the oracle's
                suffix = (
                    ("" if error == "none" else f"-{error}")
                    + ("" if pads == DEFAULT_PADS else f"-pads{pads}")
                    + ("" if cell == DEFAULT_CELL else f"-{cell}")
                    + ("" if home == DEFAULT_HOME else f"-home{home}")
                )
                rollouts.append(
                    Rollout(
                        rollout_id=f"{cultivar}-{hydration}-{policy_label(policy)}-sf{safety:g}{suffix}-{k:03d}",
                        seed=seed,
                        cultivar=cultivar,
                        hydration=hydration,
                        k=k,
                        policy=policy,
                        safety_factor=float(safety),
                        assumption_error=error,
                        friction=friction,
                        mass_scale=mass_scale,
                        stiffness_scale=stiffness_scale,
                        pads=pads,
                        cell=cell,
                        home=home,
                    )
                )
    return rollouts
