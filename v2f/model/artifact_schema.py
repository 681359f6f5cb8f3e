"""The schema of a model's metadata.json: every field typed and ranged, so an edited file is refused, not trusted.

Declared with `v2f.schema`, as every file format is. The ranges are what training can produce with room to spare; the
manifest (`v2f.model.artifacts`) catches an edit within them.
"""

from __future__ import annotations

import math
from typing import Any

from v2f.errors import InputError
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES
from v2f.model.domain import CHECKED
from v2f.model.features import FEATURE_NAMES
from v2f.schema import (
    FINITE,
    Format,
    boolean,
    check,
    exactly,
    integer,
    mapping,
    number,
    one_of,
    optional,
    sha256_hex,
    sized,
    text,
)

GROUPS = tuple(f"{c}/{h}" for c in CULTIVARS for h in HYDRATION_STATES)
POSITIVE = number(0.0, math.inf, low_open=True)
WIDTHS = sized(integer(1, 4096), 0, 8)
GROUP_LIST = sized(one_of(*GROUPS), 1, len(GROUPS))
DOMAIN_BOUNDS = {c: POSITIVE for c in CHECKED}
EPS_Y = number(0.0, 100.0, low_open=True)  # percent

COMMON = {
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
    "conformal_stiffness_errors": sized(number(-20.0, 20.0), 1, 10**7),  # the same rows: held-out log E* error
    "stiffness_log_sd": number(0.0, 5.0, low_open=True),  # RMS of Stage 1's log E* error, training rows
    "stiffness_slope": number(-5.0, 5.0),  # d log(sigma residual) / d log E* error on the same rows
}


def schema_of(kind: str) -> dict:
    return COMMON | (PAPER if kind == "paper" else PROPOSED)


def _by_kind(metadata: Any) -> str | None:
    kind = metadata.get("kind") if isinstance(metadata, dict) else None
    if kind not in ("proposed", "paper"):
        return f"kind: expected 'proposed' or 'paper', got {kind!r}"
    try:
        check(metadata, schema_of(kind), "")
    except InputError as exc:
        return str(exc).removeprefix(": ")
    return None


MODEL_FORMAT = "v2f-model/6"
MODEL_METADATA = Format("metadata.json", MODEL_FORMAT, _by_kind, "model metadata")
