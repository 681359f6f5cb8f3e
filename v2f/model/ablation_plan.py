"""What `v2f ablate-alpha` runs: the alphas, seeds and ensemble size from its flags, else its [ablation] table."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from v2f.errors import InputError

MAX_SEEDS = 100
MAX_MEMBERS = 32  # an ensemble's members; beyond this the fits take hours and add nothing to the spread
DEFAULTS = {"alphas": "0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1", "seeds": 3, "members": 1, "seed": 0}


@dataclass(frozen=True)
class AblationPlan:
    alphas: list[float]
    seeds: list[int]
    members: int


def ablation_plan(
    config: Path | None, alphas: str | None, seeds: int | None, members: int | None, first_seed: int | None
) -> AblationPlan:
    """Each setting from its flag (not None), else the config's [ablation] table, else DEFAULTS."""
    from v2f.config import MAX_SEED, ranged, read_toml_table

    table = read_toml_table(config, "ablation")
    unknown = set(table) - set(DEFAULTS)
    if unknown:
        raise InputError(f"{config}: unknown [ablation] keys {', '.join(sorted(unknown))}")
    flags = {"alphas": alphas, "seeds": seeds, "members": members, "seed": first_seed}
    chosen = {}
    for key, flag in flags.items():
        value = table.get(key, DEFAULTS[key]) if flag is None else flag
        chosen[key] = ",".join(map(str, value)) if isinstance(value, list) else value
    text = str(chosen["alphas"])
    items = text.split(",")
    if any(not item.strip() for item in items):
        raise InputError(f"--alphas: expected comma-separated numbers without empty items, got {text!r}")
    alpha_values = [ranged("--alphas", item.strip(), float, 0.0, 1.0) for item in items]
    n_seeds = ranged("--seeds", chosen["seeds"], int, 1, MAX_SEEDS)
    first = ranged("--seed", chosen["seed"], int, 0, MAX_SEED)
    members = ranged("--members", chosen["members"], int, 1, MAX_MEMBERS)
    return AblationPlan(alphas=alpha_values, seeds=list(range(first, first + n_seeds)), members=members)
