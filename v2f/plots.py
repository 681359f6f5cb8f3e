"""Figures a researcher looks at; all are written atomically as PNG."""

from __future__ import annotations

from pathlib import Path

import matplotlib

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
        ax.annotate(f"{label}\n(D={d:.2f} mm, F={f:.2f} N)", (d, f), textcoords="offset points", xytext=(-10, 12),
                    ha="right", fontsize=8, color=color)  # fmt: skip
        ax.plot([d, d], [0, f], ls=":", color=color, lw=0.8)
    ax.set_xlabel("deformation D (mm)")
    ax.set_ylabel("force F (N)")
    ax.set_title(title or "Force-deformation curve")
    ax.set_xlim(left=0)
    ax.set_ylim(0, 1.2 * float(curve.force_n.max()))
    ax.grid(alpha=0.3)
    save_figure(fig, path)
