"""GroupKFold evaluation of V2F against the baselines: the paper's Table I, the fold summary and interval calibration.

Every model with intervals (both V2F rows) is scored on the held-out groups of the folds: two-sided 90 % coverage,
the one-sided lower bound's coverage (what the set-point relies on) and the mean width.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from sklearn.metrics import mean_absolute_error, mean_squared_error, r2_score
from sklearn.model_selection import GroupKFold, GroupShuffleSplit
from tqdm import tqdm

from v2f.errors import InputError
from v2f.model.baselines import BASELINES
from v2f.model.features import TARGET, groups_of
from v2f.model.proposed import V2FProposed
from v2f.model.v2f_model import V2FModel

PROPOSED = "V2F (proposed)"
PAPER = "V2F (paper)"
DATA_MLP = "MLP (data only)"
N_FOLDS = 5
MIN_GROUPS = 5


@dataclass
class Evaluation:
    table: pd.DataFrame  # Table I: one row per model
    folds: pd.DataFrame  # per model and fold: train/val R2 and RMSE
    holdout_groups: list[str]
    calibration: dict[str, dict[str, float]]  # per model with intervals
    warnings: list[str] = field(default_factory=list)  # one line per fold whose R2 is below 0
    seconds: dict[str, float] = field(default_factory=dict)


def model_factories(alpha: float, seed: int, n_members: int = 5) -> dict[str, Callable[[], object]]:
    """The baselines, the data-only MLP (the paper's Stage 3 without Stage 2), V2F as published, V2F proposed."""
    factories: dict[str, Callable[[], object]] = {name: (lambda f=f: f(seed)) for name, f in BASELINES.items()}
    factories[DATA_MLP] = lambda: V2FModel(alpha=0.0, seed=seed, n_members=1, use_stage2=False)
    factories[PAPER] = lambda: V2FModel(alpha=alpha, seed=seed, n_members=n_members)
    factories[PROPOSED] = lambda: V2FProposed(seed=seed)
    return factories


def _scores(y: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    return {
        "r2": float(r2_score(y, pred)),
        "rmse": float(np.sqrt(mean_squared_error(y, pred))),
        "mae": float(mean_absolute_error(y, pred)),
    }


def check_groups(frame: pd.DataFrame, n_folds: int = N_FOLDS) -> None:
    """Enough groups and rows for group-held-out folds (cv) and the proposed model's inner folds (train)."""
    n_groups = len(set(groups_of(frame)))
    if len(frame) < n_folds:
        raise InputError(f"data: {len(frame)} row(s), fewer than the {n_folds} folds")
    if n_groups < max(MIN_GROUPS, n_folds):
        raise InputError(
            f"data: {n_groups} (date_type, hydration_state) group(s); group-held-out folds need at "
            f"least {max(MIN_GROUPS, n_folds)}"
        )


def group_folds(frame: pd.DataFrame, n_folds: int = N_FOLDS) -> list[tuple[np.ndarray, np.ndarray]]:
    """GroupKFold over g = (date_type, hydration_state): no group is ever in both train and validation."""
    check_groups(frame, n_folds)
    groups = groups_of(frame)
    return list(GroupKFold(n_splits=n_folds).split(frame, groups=groups))


def holdout_split(frame: pd.DataFrame, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The Table I validation split: whole groups (about a fifth of them) held out, chosen by the seed."""
    splitter = GroupShuffleSplit(n_splits=1, test_size=0.2, random_state=seed)
    return next(splitter.split(frame, groups=groups_of(frame)))


def cross_validate(
    frame: pd.DataFrame, factory: Callable[[], object], folds: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[list[dict[str, float]], list[pd.DataFrame]]:
    """Fit on each fold's training groups; returns per-fold scores and, for V2F, the validation details."""
    y = frame[TARGET].to_numpy(float)
    rows, details = [], []
    for k, (train, val) in enumerate(folds):
        model = factory()
        model.fit(frame.iloc[train])
        pred_train = model.predict(frame.iloc[train])
        row = {"fold": k + 1, "val_groups": ", ".join(sorted(set(groups_of(frame.iloc[val]))))}
        row |= {f"train_{m}": v for m, v in _scores(y[train], pred_train).items()}
        if hasattr(model, "predict_details"):
            detail = model.predict_details(frame.iloc[val]).assign(y=y[val], fold=k + 1)
            details.append(detail)
            pred_val = detail["sigma_hat_kPa"].to_numpy()
        else:
            pred_val = model.predict(frame.iloc[val])
        row |= {f"val_{m}": v for m, v in _scores(y[val], pred_val).items()}
        rows.append(row)
    return rows, details


def evaluate(
    frame: pd.DataFrame, alpha: float = 0.2, seed: int = 0, progress: bool = False, n_members: int = 5
) -> Evaluation:
    folds = group_folds(frame)
    train, val = holdout_split(frame, seed)
    y = frame[TARGET].to_numpy(float)
    table, fold_rows, seconds, calibration, warnings = [], [], {}, {}, []
    for name, factory in tqdm(model_factories(alpha, seed, n_members).items(), desc="models", disable=not progress):
        start = time.perf_counter()
        rows, details = cross_validate(frame, factory, folds)
        model = factory()
        model.fit(frame.iloc[train])
        held = _scores(y[val], model.predict(frame.iloc[val]))
        seconds[name] = time.perf_counter() - start
        r2 = np.array([r["val_r2"] for r in rows])
        entry = {
            "model": name,
            "val_rmse_kPa": held["rmse"],
            "val_r2": held["r2"],
            "val_mae_kPa": held["mae"],
            "cv_r2_mean": float(r2.mean()),
            "cv_r2_std": float(r2.std(ddof=0)),
            "cv_rmse_mean_kPa": float(np.mean([r["val_rmse"] for r in rows])),
            "cv_mae_mean_kPa": float(np.mean([r["val_mae"] for r in rows])),
            "coverage_90": np.nan,
            "lower_bound_coverage": np.nan,
            "interval_width_kPa": np.nan,
        }
        if details:
            calibration[name] = interval_calibration(pd.concat(details))
            entry |= {
                "coverage_90": calibration[name]["coverage"],
                "lower_bound_coverage": calibration[name]["above_lower_bound"],
                "interval_width_kPa": calibration[name]["mean_width_kPa"],
            }
        table.append(entry)
        fold_rows += [{"model": name, **r} for r in rows]
        warnings += [
            f"warning: {name}, fold {r['fold']} (held out {r['val_groups']}): R2 {r['val_r2']:.2f} < 0"
            for r in rows
            if r["val_r2"] < 0
        ]
    return Evaluation(
        pd.DataFrame(table),
        pd.DataFrame(fold_rows),
        sorted(set(groups_of(frame.iloc[val]))),
        calibration,
        warnings,
        seconds,
    )


def interval_calibration(details: pd.DataFrame) -> dict[str, float]:
    """How often held-out groups fall inside the stated 90 % interval, and above the one-sided 95 % lower bound."""
    inside = (details["y"] >= details["sigma_lower_kPa"]) & (details["y"] <= details["sigma_upper_kPa"])
    above_lower = details["y"] >= details["sigma_lower_bound_kPa"]
    return {
        "nominal_coverage": 0.90,
        "coverage": float(inside.mean()),
        "above_lower_bound": float(above_lower.mean()),
        "mean_width_kPa": float((details["sigma_upper_kPa"] - details["sigma_lower_kPa"]).mean()),
    }


def table1_markdown(evaluation: Evaluation, with_folds: bool = True) -> str:
    """Table I as markdown: per model the validation split's scores, CV R2 mean/std, CV RMSE and, where the model
    has intervals, their coverage, lower-bound coverage and mean width; then each fold's held-out groups and a
    warning line per fold with R2 < 0."""
    lines = [
        f"Validation split: held-out groups {', '.join(evaluation.holdout_groups)}. CV: 5-fold GroupKFold.",
        "",
        "| Model | Val RMSE (kPa) | Val R2 | CV R2 mean | CV R2 std | CV RMSE (kPa) | 90 % coverage "
        "| lower-bound coverage | mean width (kPa) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in evaluation.table.itertuples():
        intervals = (
            "| | |"
            if np.isnan(r.coverage_90)
            else f"| {r.coverage_90:.3f} | {r.lower_bound_coverage:.3f} | {r.interval_width_kPa:.3f}"
        )
        lines.append(
            f"| {r.model} | {r.val_rmse_kPa:.3f} | {r.val_r2:.3f} | {r.cv_r2_mean:.3f} | {r.cv_r2_std:.3f} "
            f"| {r.cv_rmse_mean_kPa:.3f} {intervals} |"
        )
    if with_folds:
        held = evaluation.folds.drop_duplicates("fold")[["fold", "val_groups"]]
        lines += ["", *[f"Fold {f.fold} holds out {f.val_groups}." for f in held.itertuples()]]
    if evaluation.warnings:
        lines += ["", *evaluation.warnings]
    return "\n".join(lines) + "\n"
