"""Figures a researcher looks at; all are written atomically as PNG."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from v2f.io import atomic_write
from v2f.lab.compression import Curve
from v2f.lab.detect import CurvePoints


def save_figure(fig: plt.Figure, path: Path) -> None:
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=130, bbox_inches="tight", format="png"))
    plt.close(fig)


def plot_force_deformation(curve: Curve, points: CurvePoints, path: Path, title: str = "") -> None:
    """The paper's force-deformation figure with the linear limit LL, bioyield y and rupture R marked."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(curve.deformation_m * 1e3, curve.force_n, color="0.35", lw=1.0, label="measured")
    marks = [("LL", points.linear_limit, "tab:blue"), ("y", points.bioyield, "tab:orange")]
    if points.rupture is not None:
        marks.append(("R", points.rupture, "tab:red"))
    for label, point, color in marks:
        d, f = point.deformation_m * 1e3, point.force_n
        ax.plot([d], [f], "o", color=color, ms=7, zorder=3)
        ax.annotate(
            f"{label}\n(D={d:.2f} mm, F={f:.2f} N)",
            (d, f),
            textcoords="offset points",
            xytext=(-10, 12),
            ha="right",
            fontsize=8,
            color=color,
        )
        ax.plot([d, d], [0, f], ls=":", color=color, lw=0.8)
    ax.set_xlabel("deformation D (mm)")
    ax.set_ylabel("force F (N)")
    ax.set_title(title or "Force-deformation curve")
    ax.set_xlim(left=0)
    ax.set_ylim(0, 1.2 * float(curve.force_n.max()))
    ax.grid(alpha=0.3)
    save_figure(fig, path)


def plot_fold_summary(folds: pd.DataFrame, model: str, path: Path) -> None:
    """The paper's fold-summary figure: per-fold train and validation R2 and RMSE, dashed means."""
    data = folds[folds["model"] == model]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    x = np.arange(len(data))
    for ax, metric, label in ((axes[0], "r2", "R$^2$"), (axes[1], "rmse", "RMSE (kPa)")):
        for split, color in (("train", "tab:blue"), ("val", "tab:orange")):
            values = data[f"{split}_{metric}"].to_numpy()
            ax.bar(x + (-0.2 if split == "train" else 0.2), values, 0.4, color=color, label=split.capitalize())
            ax.axhline(values.mean(), color=color, ls="--", lw=1)
        ax.set_xticks(x, [f"Fold {k}" for k in data["fold"]])
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend()
    fig.suptitle(f"{model}: GroupKFold over (date_type, hydration_state)")
    save_figure(fig, path)


def plot_alpha_ablation(summary: pd.DataFrame, path: Path) -> None:
    """CV R2 against alpha, with the Stage-2-alone and Stage-3-alone references as horizontal lines."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    sweep = summary[summary["variant"] == "V2F"].sort_values("alpha")
    ax.errorbar(
        sweep["alpha"], sweep["cv_r2_mean"], yerr=sweep["cv_r2_seed_std"].fillna(0), marker="o", capsize=3, label="V2F"
    )
    for (variant, row), style in zip(
        summary[summary["variant"] != "V2F"].set_index("variant").iterrows(), (":", "-."), strict=False
    ):
        ax.axhline(row["cv_r2_mean"], ls=style, color="0.4", label=variant)
    ax.set_xlabel(r"$\alpha$ (weight of the physics loss)")
    ax.set_ylabel("CV R$^2$ (mean over folds)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path)


def plot_force_traces(episodes: dict, path) -> None:
    """Load cell and gripper width against time for each episode, with its set-point and phases."""
    fig, axes = plt.subplots(len(episodes), 1, figsize=(8, 2.6 * len(episodes)), sharex=True, squeeze=False)
    for ax, (name, result) in zip(axes[:, 0], episodes.items(), strict=True):
        t = [s.time_s for s in result.world.samples]
        ax.plot(t, [s.load_cell_n for s in result.world.samples], color="tab:red", label="load cell (N)")
        if result.log.setpoint is not None:
            ax.axhline(result.log.setpoint.F_set_N, color="tab:red", ls="--", lw=0.8, label="F_set")
            ax.axhline(result.log.setpoint.F_slip_N, color="tab:gray", ls=":", lw=0.8, label="Coulomb minimum")
        width = ax.twinx()
        width.plot(t, [s.gripper_width_m * 1e3 for s in result.world.samples], color="tab:blue", lw=0.8)
        width.set_ylabel("gripper width (mm)", color="tab:blue")
        for phase, when in result.log.phase_times_s.items():
            if phase in ("close", "lift", "transport", "release", "rescan"):
                ax.axvline(when, color="k", lw=0.4)
                ax.text(when, ax.get_ylim()[1] * 0.92, phase, fontsize=7, rotation=90, va="top")
        ax.set_ylabel("force (N)")
        title = f"{name}: {result.log.outcome}"
        if result.log.outcome != "placed" and result.log.reason:  # the panel has no grip to show: say why
            title = textwrap.fill(f"{title} ({result.log.reason})", 110)
        ax.set_title(title, fontsize=9 if "\n" not in title else 8)
        ax.legend(loc="upper left", fontsize=7)
    axes[-1, 0].set_xlabel("simulated time (s)")
    save_figure(fig, path)
