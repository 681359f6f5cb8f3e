"""GroupKFold evaluation of V2F against the baselines: the paper's Table I, the fold summary and interval calibration."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from sklearn.metrics import mean_absolute_error, mean_squared_error, r2_score
from sklearn.model_selection import GroupKFold, GroupShuffleSplit
from tqdm import tqdm

from v2f.model.baselines import BASELINES
from v2f.model.features import TARGET, groups_of
from v2f.model.v2f_model import V2FModel

PROPOSED = "V2F (proposed)"
N_FOLDS = 5


@dataclass
class Evaluation:
    table: pd.DataFrame  # Table I: one row per model
    folds: pd.DataFrame  # per model and fold: train/val R2 and RMSE
    holdout_groups: list[str]
    calibration: dict[str, float]
    seconds: dict[str, float] = field(default_factory=dict)


def model_factories(alpha: float, seed: int, n_members: int = 5) -> dict[str, Callable[[], object]]:
    factories: dict[str, Callable[[], object]] = {name: (lambda f=f: f(seed)) for name, f in BASELINES.items()}
    factories[PROPOSED] = lambda: V2FModel(alpha=alpha, seed=seed, n_members=n_members)
    return factories


def _scores(y: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    return {"r2": float(r2_score(y, pred)), "rmse": float(np.sqrt(mean_squared_error(y, pred))),
            "mae": float(mean_absolute_error(y, pred))}  # fmt: skip


def group_folds(frame: pd.DataFrame, n_folds: int = N_FOLDS) -> list[tuple[np.ndarray, np.ndarray]]:
    """GroupKFold over g = (date_type, hydration_state): no group is ever in both train and validation."""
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
        if isinstance(model, V2FModel):
            detail = model.predict_details(frame.iloc[val]).assign(y=y[val], fold=k + 1)
            details.append(detail)
            pred_val = detail["sigma_hat_kPa"].to_numpy()
        else:
            pred_val = model.predict(frame.iloc[val])
        row |= {f"val_{m}": v for m, v in _scores(y[val], pred_val).items()}
        rows.append(row)
    return rows, details


def evaluate(frame: pd.DataFrame, alpha: float = 0.2, seed: int = 0, progress: bool = False) -> Evaluation:
    folds = group_folds(frame)
    train, val = holdout_split(frame, seed)
    y = frame[TARGET].to_numpy(float)
    table, fold_rows, seconds = [], [], {}
    details: list[pd.DataFrame] = []
    factories = model_factories(alpha, seed)
    for name, factory in tqdm(factories.items(), desc="models", disable=not progress):
        start = time.perf_counter()
        rows, model_details = cross_validate(frame, factory, folds)
        details += model_details
        model = factory()
        model.fit(frame.iloc[train])
        held = _scores(y[val], model.predict(frame.iloc[val]))
        seconds[name] = time.perf_counter() - start
        r2 = np.array([r["val_r2"] for r in rows])
        table.append({
            "model": name, "val_rmse_kPa": held["rmse"], "val_r2": held["r2"], "val_mae_kPa": held["mae"],
            "cv_r2_mean": float(r2.mean()), "cv_r2_std": float(r2.std(ddof=0)),
            "cv_rmse_mean_kPa": float(np.mean([r["val_rmse"] for r in rows])),
            "cv_mae_mean_kPa": float(np.mean([r["val_mae"] for r in rows])),
        })  # fmt: skip
        fold_rows += [{"model": name, **r} for r in rows]
    return Evaluation(pd.DataFrame(table), pd.DataFrame(fold_rows), sorted(set(groups_of(frame.iloc[val]))),
                      interval_calibration(pd.concat(details)), seconds)  # fmt: skip


def interval_calibration(details: pd.DataFrame) -> dict[str, float]:
    """How often held-out groups fall inside the stated 90 % interval, and inside the lower bound alone."""
    inside = (details["y"] >= details["sigma_lower_kPa"]) & (details["y"] <= details["sigma_upper_kPa"])
    above_lower = details["y"] >= details["sigma_lower_kPa"]
    return {"nominal_coverage": 0.90, "coverage": float(inside.mean()), "above_lower_bound": float(above_lower.mean()),
            "mean_width_kPa": float((details["sigma_upper_kPa"] - details["sigma_lower_kPa"]).mean())}  # fmt: skip
