"""A campaign's configuration and its rollouts: a deterministic list, each with its own id and seed."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from v2f.errors import InputError
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES, check_group


@dataclass(frozen=True)
class CampaignConfig:
    name: str = "campaign"
    seed: int = 0
    cultivars: tuple[str, ...] = CULTIVARS
    hydrations: tuple[str, ...] = HYDRATION_STATES
    fruits_per_cell: int = 10
    safety_factors: tuple[float, ...] = (0.9,)
    # Domain randomisation: uniform ranges (low, high).
    friction_range: tuple[float, float] = (0.4, 0.6)
    mass_scale_range: tuple[float, float] = (0.9, 1.1)
    stiffness_scale_range: tuple[float, float] = (0.85, 1.15)
    camera_jitter_m: float = 0.005
    recordings: bool = False  # an .rrd per rollout (large)
    episode_overrides: tuple[str, ...] = field(default_factory=tuple)  # SECTION.KEY=VALUE for every episode

    @classmethod
    def from_toml(cls, path: Path) -> CampaignConfig:
        from v2f.config import build_config, read_toml_table

        config = build_config(cls, read_toml_table(path, "campaign", required=True), None, str(path))
        config.validate(str(path))
        return config

    def validate(self, source: str = "campaign") -> None:
        for c, h in itertools.product(self.cultivars, self.hydrations):
            check_group(c, h, source)
        if self.fruits_per_cell < 1 or not self.safety_factors:
            raise InputError(f"{source}: fruits_per_cell must be at least 1 and safety_factors not empty")
        for lo, hi in (self.friction_range, self.mass_scale_range, self.stiffness_scale_range):
            if not 0 < lo <= hi:
                raise InputError(f"{source}: randomisation ranges must be (low, high) with 0 < low <= high")
        # Every rollout's envelope before the first one runs: each safety factor at both ends of the friction range.
        from v2f.model.setpoint import GraspEnvelopeConfig, check_envelope

        for safety, friction in itertools.product(self.safety_factors, self.friction_range):
            check_envelope(GraspEnvelopeConfig(safety_factor=safety, friction_coefficient=friction), source)


@dataclass(frozen=True)
class Rollout:
    rollout_id: str
    seed: int
    cultivar: str
    hydration: str
    safety_factor: float
    friction: float
    mass_scale: float
    stiffness_scale: float

    def overrides(self, campaign: CampaignConfig) -> list[str]:
        return [
            *campaign.episode_overrides,
            f"scene.pad_friction={self.friction}",
            f"envelope.friction_coefficient={self.friction}",
            f"scene.density_scale={self.mass_scale}",
            f"scene.stiffness_scale={self.stiffness_scale}",
            f"scene.camera_jitter_m={campaign.camera_jitter_m}",
            f"envelope.safety_factor={self.safety_factor}",
        ]


def plan(campaign: CampaignConfig) -> list[Rollout]:
    """Every rollout of the campaign, in a fixed order; each draws from its own seed stream."""
    rollouts = []
    index = 0
    for cultivar in campaign.cultivars:
        for hydration in campaign.hydrations:
            for safety in campaign.safety_factors:
                for k in range(campaign.fruits_per_cell):
                    rng = np.random.default_rng(np.random.SeedSequence(entropy=campaign.seed, spawn_key=(index,)))
                    seed = int(rng.integers(0, 2**31 - 1))
                    rollouts.append(
                        Rollout(
                            rollout_id=f"{cultivar}-{hydration}-sf{safety:g}-{k:03d}",
                            seed=seed,
                            cultivar=cultivar,
                            hydration=hydration,
                            safety_factor=float(safety),
                            friction=round(float(rng.uniform(*campaign.friction_range)), 4),
                            mass_scale=round(float(rng.uniform(*campaign.mass_scale_range)), 4),
                            stiffness_scale=round(float(rng.uniform(*campaign.stiffness_scale_range)), 4),
                        )
                    )
                    index += 1
    return rollouts
