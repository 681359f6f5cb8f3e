"""The schema of a model's metadata.json: every field typed and ranged, so an edited file is refused, not trusted.

A schema is a nested value: a dict maps each key to its schema (no other key allowed; a key is required unless its
schema is `optional(...)`), a list `[item]` is a list of any length, and a callable checks one value and returns None or what is wrong. `check(value, schema, where)`
raises InputError naming the file and the field. The ranges are what training can produce with room to spare; the
manifest (`v2f.model.artifacts`) catches an edit within them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

from v2f.errors import InputError
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES
from v2f.model.domain import CHECKED
from v2f.model.features import FEATURE_NAMES

Check = Callable[[Any], str | None]
HEX64 = re.compile(r"[0-9a-f]{64}")


def number(low: float = -math.inf, high: float = math.inf, low_open: bool = False) -> Check:
    """A finite number (not a bool) in [low, high], or (low, high] when `low_open`."""

    def check(v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            return f"expected a finite number, got {v!r}"
        if v < low or v > high or (low_open and v == low):
            return f"expected a number in {'(' if low_open else '['}{low:g}, {high:g}], got {v!r}"
        return None

    return check


def integer(low: int, high: int) -> Check:
    def check(v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
            return f"expected a whole number in [{low}, {high}], got {v!r}"
        return None

    return check


def one_of(*choices: Any) -> Check:
    return lambda v: None if v in choices else f"expected one of {', '.join(map(repr, choices))}, got {v!r}"


def exactly(expected: Any) -> Check:
    return lambda v: None if v == expected else f"expected {expected!r}"


def text(v: Any) -> str | None:
    return None if isinstance(v, str) else f"expected a string, got {v!r}"


def boolean(v: Any) -> str | None:
    return None if isinstance(v, bool) else f"expected true or false, got {v!r}"


def sha256_hex(v: Any) -> str | None:
    return None if isinstance(v, str) and HEX64.fullmatch(v) else f"expected a sha256 hex digest, got {v!r}"


def mapping(keys: Check, values: Any) -> Check:
    """A dict of any keys passing `keys`, each value passing the schema `values`; checked in `check`."""
    return _Mapping(keys, values)


class _Mapping:
    def __init__(self, keys: Check, values: Any):
        self.keys, self.values = keys, values


class optional:
    """A key that may be absent; when present its value passes `schema`."""

    def __init__(self, schema: Any):
        self.schema = schema


def check(value: Any, schema: Any, where: str) -> None:
    """Raise InputError `where: what is wrong` at the first value that does not fit the schema."""
    if isinstance(schema, dict):
        if not isinstance(value, dict):
            raise InputError(f"{where}: expected an object, got {type(value).__name__}")
        required = {k for k, sub in schema.items() if not isinstance(sub, optional)}
        missing, extra = sorted(required - value.keys()), sorted(value.keys() - schema.keys())
        if missing or extra:
            what = "; ".join(
                part
                for part in (
                    f"missing {', '.join(missing)}" if missing else "",
                    f"unknown {', '.join(extra)}" if extra else "",
                )
                if part
            )
            raise InputError(f"{where}: {what}")
        for key, sub in schema.items():
            if key in value:
                check(value[key], sub.schema if isinstance(sub, optional) else sub, f"{where}: {key}")
    elif isinstance(schema, _Mapping):
        if not isinstance(value, dict):
            raise InputError(f"{where}: expected an object, got {type(value).__name__}")
        for key, item in value.items():
            if problem := schema.keys(key):
                raise InputError(f"{where}: key {key!r}: {problem}")
            check(item, schema.values, f"{where}: {key}")
    elif isinstance(schema, list):
        if not isinstance(value, list):
            raise InputError(f"{where}: expected a list, got {type(value).__name__}")
        for i, item in enumerate(value):
            check(item, schema[0], f"{where}[{i}]")
    elif problem := schema(value):
        raise InputError(f"{where}: {problem}")


def sized(item: Check, low: int, high: int) -> Check:
    """A list of `low` to `high` values, each passing `item`."""

    def check_list(v: Any) -> str | None:
        if not isinstance(v, list) or not low <= len(v) <= high:
            return f"expected a list of {low} to {high} values"
        return next((f"[{i}]: {p}" for i, x in enumerate(v) if (p := item(x))), None)

    return check_list


GROUPS = tuple(f"{c}/{h}" for c in CULTIVARS for h in HYDRATION_STATES)
FINITE = number()
POSITIVE = number(0.0, math.inf, low_open=True)
WIDTHS = sized(integer(1, 4096), 0, 8)
GROUP_LIST = sized(one_of(*GROUPS), 1, len(GROUPS))
DOMAIN_BOUNDS = {c: POSITIVE for c in CHECKED}
EPS_Y = number(0.0, 100.0, low_open=True)  # percent

COMMON = {
    "format": text,  # compared with FORMAT before the schema
    "feature_order": exactly(list(FEATURE_NAMES)),
    "category_levels": exactly({"date_type": list(CULTIVARS), "hydration_state": list(HYDRATION_STATES)}),
    "kind": one_of("proposed", "paper"),
    "domain": {"groups": GROUP_LIST, "minimum": DOMAIN_BOUNDS, "maximum": DOMAIN_BOUNDS},
    "eps_y_prior": {
        "by_group": mapping(one_of(*GROUPS), EPS_Y),
        "by_cultivar": mapping(one_of(*CULTIVARS), EPS_Y),
        "all": EPS_Y,
    },
    "versions": mapping(text, text),
    "files": mapping(text, sha256_hex),
    "data": optional({"path": text, "sha256": sha256_hex, "rows": integer(1, 10**9)}),  # what it was trained on
    "manifest_sha256": sha256_hex,
}

PAPER = {
    "params": {
        "alpha": number(0.0, 1.0),
        "hidden": WIDTHS,
        "epochs": integer(1, 10**6),
        "learning_rate": number(0.0, 1.0, low_open=True),
        "weight_decay": number(0.0, 1.0),
        "patience": integer(1, 10**6),
        "inner_fraction": number(0.0, 0.9, low_open=True),
        "n_members": integer(0, 100),
        "seed": integer(0, 2**63),
        "use_stage2": boolean,
        "learn_hertz_scale": boolean,
    },
    "dropped_reference": exactly({"date_type": "Ajwa", "hydration_state": "Dried"}),
    "scaler": {
        "mean": sized(FINITE, len(FEATURE_NAMES), len(FEATURE_NAMES)),
        "scale": sized(POSITIVE, len(FEATURE_NAMES), len(FEATURE_NAMES)),
    },
    "residual_scale_kPa": number(0.0, 1e4, low_open=True),
    "hertz_scale": number(1e-3, 1e3),  # kappa: the raw Hertz expression is a few times off the measured stress
    "aleatoric_relative": number(0.0, 10.0),
    "training": [
        {
            "epochs": integer(1, 10**6),
            "best_inner_loss": number(0.0),
            "inner_residual_rmse_kpa": number(0.0),
            "inner_relative_rmse": number(0.0),
        }
    ],
}

LINEAR = {"intercept": FINITE, "weights": sized(FINITE, 1, 1000)}
PENALTIES = sized(POSITIVE, 1, 100)
CANDIDATE = {"penalties": PENALTIES, "hidden": WIDTHS, "alpha": number(0.0, 1.0), "mse": number(0.0)}
PROPOSED = {
    "params": {
        "capacities": [WIDTHS],
        "stage2_penalties": PENALTIES,
        "interaction_penalties": PENALTIES,
        "main_penalty": POSITIVE,
        "inner_folds": integer(2, 100),
        "epochs": integer(1, 10**6),
        "learning_rate": number(0.0, 1.0, low_open=True),
        "weight_decay": number(0.0, 1.0),
        "seed": integer(0, 2**63),
        "robust": boolean,
    },
    "log_mean": sized(FINITE, 1, 100),
    "log_scale": sized(POSITIVE, 1, 100),
    "modulus": LINEAR,
    "poisson": LINEAR,
    "hertz": LINEAR,
    "penalties": sized(POSITIVE, 2, 2),
    "hidden": WIDTHS,
    "alpha": number(0.0, 1.0),
    "selection": {"candidates": [CANDIDATE], "chosen": CANDIDATE, "inner_folds": integer(2, 100)},
    "conformal_residuals": sized(number(-20.0, 20.0), 1, 10**7),  # log(y / y_hat): e^20 is far beyond any fit
    "conformal_groups": sized(one_of(*GROUPS), 1, 10**7),  # the held-out group of each residual
    "conformal_prior_eps_residuals": sized(number(-20.0, 20.0), 1, 10**7),  # the same rows, eps_y from the prior
    "stiffness_log_sd": number(0.0, 5.0, low_open=True),  # RMS of Stage 1's log E* error, training rows
    "stiffness_slope": number(-5.0, 5.0),  # d log(sigma residual) / d log E* error on the same rows
}


def schema_of(kind: str) -> dict:
    return COMMON | (PAPER if kind == "paper" else PROPOSED)
