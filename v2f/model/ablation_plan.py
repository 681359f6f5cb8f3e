"""What `v2f ablate-alpha` runs: the alphas, seeds and ensemble size from its flags, else its [ablation] table."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from v2f.errors import InputError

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
    from v2f.config import read_toml_table

    table = read_toml_table(config, "ablation")
    unknown = set(table) - set(DEFAULTS)
    if unknown:
        raise InputError(f"{config}: unknown [ablation] keys {', '.join(sorted(unknown))}")
    flags = {"alphas": alphas, "seeds": seeds, "members": members, "seed": first_seed}
    chosen = {}
    for key, flag in flags.items():
        value = table.get(key, DEFAULTS[key]) if flag is None else flag
        chosen[key] = ",".join(map(str, value)) if isinstance(value, list) else value
    alpha_values = _float_list(str(chosen["alphas"]), "--alphas")
    if any(not 0.0 <= a <= 1.0 for a in alpha_values):
        raise InputError(f"--alphas: every alpha must lie in [0, 1], got {chosen['alphas']}")
    if chosen["seeds"] < 1:
        raise InputError(f"--seeds: need at least one seed, got {chosen['seeds']}")
    seed_list = list(range(chosen["seed"], chosen["seed"] + chosen["seeds"]))
    return AblationPlan(alphas=alpha_values, seeds=seed_list, members=chosen["members"])


def _float_list(text: str, option: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{option}: expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise InputError(f"{option}: empty list")
    return values
