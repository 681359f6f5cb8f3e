"""The alpha ablation of the physics-guided loss, plus Stage 2 alone and Stage 3 without Stage 2."""

from __future__ import annotations

import numpy as np
import pandas as pd
from tqdm import tqdm

from v2f.model.evaluate import cross_validate, group_folds
from v2f.model.v2f_model import V2FModel

STAGE2_ONLY = "Stage 2 alone (Hertz)"
STAGE3_ONLY = "Stage 3 without Stage 2 (data MLP)"


def ablate_alpha(
    frame: pd.DataFrame, alphas: list[float], seeds: list[int], n_members: int = 1, progress: bool = False
) -> pd.DataFrame:
    """CV R2 (mean over folds) for every (variant, alpha, seed); one row each."""
    folds = group_folds(frame)
    runs = [("V2F", a, s, {"alpha": a}) for a in alphas for s in seeds]
    runs += [(STAGE2_ONLY, np.nan, s, {"n_members": 0}) for s in seeds]
    runs += [(STAGE3_ONLY, 0.0, s, {"alpha": 0.0, "use_stage2": False}) for s in seeds]
    rows = []
    for variant, alpha, seed, params in tqdm(runs, desc="ablation", disable=not progress):
        options = {"n_members": n_members, "seed": seed, **params}
        scores, _ = cross_validate(frame, lambda o=options: V2FModel(**o), folds)
        r2 = np.array([s["val_r2"] for s in scores])
        rmse = np.array([s["val_rmse"] for s in scores])
        rows.append(
            {
                "variant": variant,
                "alpha": alpha,
                "seed": seed,
                "cv_r2_mean": float(r2.mean()),
                "cv_r2_std": float(r2.std()),
                "cv_rmse_mean_kPa": float(rmse.mean()),
            }
        )
    return pd.DataFrame(rows)


def summarise(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean and spread over seeds of each variant and alpha."""
    grouped = runs.groupby(["variant", "alpha"], dropna=False)
    return grouped.agg(
        cv_r2_mean=("cv_r2_mean", "mean"),
        cv_r2_seed_std=("cv_r2_mean", "std"),
        cv_rmse_mean_kPa=("cv_rmse_mean_kPa", "mean"),
        seeds=("seed", "count"),
    ).reset_index()
