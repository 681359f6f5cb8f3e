"""`v2f report RUN_DIR`: a self-contained HTML report and a markdown one from whatever the run directory holds:
Table I and the fold summary (`v2f cv`), the alpha ablation (`v2f ablate-alpha`), Table III (`v2f demo`), a
campaign's policies and rigs compared (success, damage, slip and refusal with Wilson 95 % intervals, cycle time and
fruits per hour, paired against `v2f`; the front of damage against success with every point labelled; success and
damage per policy and cell as heatmaps), the in-hand refinement's error against the twin's truth, success and
damage against the safety factor, the envelope (Coulomb minimum against bioyield force per cultivar and hydration),
and links to the .rrd recordings."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np
import pandas as pd

from v2f.campaign.stats import paired_against, rate_with_interval, wilson_interval
from v2f.errors import InputError
from v2f.io import atomic_write_text
from v2f.plots import save_figure
from v2f.robot.ur10e import DEFAULT_CELL, DEFAULT_HOME


def _text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text") from None


def _table(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(path, encoding="utf-8")
    except (UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: not a readable CSV table ({type(exc).__name__})") from None


def _find(run_dir: Path, name: str) -> Path | None:
    hits = sorted(run_dir.rglob(name))
    return hits[0] if hits else None


REFERENCE = "v2f"
IN_HAND_REFUSALS = ("released", "set aside")
OUTCOMES = ("success", "damage", "slip", "refused")


def campaign_rows(records: list[dict]) -> pd.DataFrame:
    """results.jsonl as a frame; rows from before the policy axis are the v2f policy with true assumptions."""
    rows = pd.DataFrame(records)
    defaults = (
        ("policy", REFERENCE),
        ("assumption_error", "none"),
        ("k", -1),
        ("pads", "foam"),
        ("cell", DEFAULT_CELL),
        ("home", DEFAULT_HOME),
        ("cycle_time_s", None),
    )
    for column, default in defaults:
        if column not in rows:
            rows[column] = default
    # Released or set aside: refused in hand, after the closing's first counts.
    refused = rows.outcome.isin(["refused", *IN_HAND_REFUSALS])
    arm = (
        rows.policy
        + rows.assumption_error.map(lambda e: "" if e == "none" else f" ({e})")
        + rows.pads.map(lambda p: "" if p == "foam" else f" [{p} pads]")
        + rows.cell.fillna(DEFAULT_CELL).map(lambda c: "" if c == DEFAULT_CELL else f" [{c}]")
        + rows.home.fillna(DEFAULT_HOME).map(lambda h: "" if h == DEFAULT_HOME else f" [{h} home]")
    )
    order = sorted(set(arm), key=lambda a: _arm_rank(rows.policy[arm == a].iloc[0], a))
    return rows.assign(
        refused=refused,
        damage=rows.damage.fillna(False).astype(bool),
        slip=rows.slip.fillna(False).astype(bool),
        success=rows.success.astype(bool),
        cycle_time_s=pd.to_numeric(rows.cycle_time_s, errors="coerce"),
        arm=pd.Categorical(arm, categories=order, ordered=True),
    )


def _arm_rank(policy: str, arm: str) -> tuple:
    """v2f first, then the other model policies, the fixed forces by force, the oracle; truth before misstatements."""
    from v2f.control.policy import FAST, MODEL_POLICIES  # here: the report's other paths need no model library

    base, _, percentile = policy.removesuffix(FAST).partition(":p")
    if base in MODEL_POLICIES:
        return (MODEL_POLICIES.index(base), float(percentile or 0.0), arm != policy, arm)
    if policy.startswith("fixed:"):
        return (len(MODEL_POLICIES), float(policy.removeprefix("fixed:")), arm != policy, arm)
    return (len(MODEL_POLICIES) + 1, 0.0, arm != policy, arm)


def _arm_keys(rows: pd.DataFrame) -> list[str]:
    return ["arm"] + (["safety_factor"] if rows.safety_factor.nunique() > 1 else [])


DAMAGE_CEILING = 0.01  # fruits per hour count only where at most this share is damaged


def fruits_per_hour(group: pd.DataFrame) -> float | None:
    """Fruits placed intact per hour of the cell: 3600 x successes / the sum of every fruit's cycle time (a refused
    fruit costs its perception and decision); None without cycle times, or where more than DAMAGE_CEILING of the
    fruits are damaged (speed bought with bruises is not counted)."""
    cycles = group.cycle_time_s.dropna()
    if len(cycles) < len(group) or not len(group) or group.damage.mean() > DAMAGE_CEILING or cycles.sum() <= 0:
        return None
    return round(3600.0 * float(group.success.sum()) / float(cycles.sum()), 1)


def policy_table(rows: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Per group: n, each outcome's rate with its Wilson 95 % interval, the median cycle time of the placed fruits,
    and the fruits per hour at damage <= 1 %."""
    records = []
    for key, group in rows.groupby(by, observed=True):
        key = key if isinstance(key, tuple) else (key,)
        placed = group.cycle_time_s[group.outcome == "placed"].dropna()
        records.append(
            {**dict(zip(by, key, strict=True)), "n": len(group)}
            | {name: rate_with_interval(group[name]) for name in OUTCOMES}
            | {
                "cycle_s": round(float(placed.median()), 2) if len(placed) else None,
                "fruits_per_hour": fruits_per_hour(group),
            }
        )
    return pd.DataFrame(records)


def paired_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Each policy against v2f on the same fruits (`stats.paired_against`)."""
    records = []
    for policy in dict.fromkeys(rows.sort_values("arm").policy):
        if policy == REFERENCE or REFERENCE not in set(rows.policy):
            continue
        records.append({"policy": policy, "reference": REFERENCE, **paired_against(rows, policy, REFERENCE)})
    return pd.DataFrame(records)


def refinement_table(rows: pd.DataFrame) -> pd.DataFrame:
    """The in-hand estimate of F_y against the twin's truth, next to the vision prior's, per refining arm and cell:
    the median absolute log error (0.1 is about 10 %) and the median signed ratio."""
    refined = rows.dropna(subset=["F_y_refined_N", "F_y_true_N"]) if "F_y_refined_N" in rows else rows.iloc[:0]
    records = []
    for (arm, cultivar, hydration), g in refined.groupby(["arm", "cultivar", "hydration"], observed=True):
        prior = np.log(g.F_y_N / g.F_y_true_N)
        post = np.log(g.F_y_refined_N / g.F_y_true_N)
        records.append(
            {
                "arm": arm,
                "cultivar": cultivar,
                "hydration": hydration,
                "n": len(g),
                "prior_abs_log_error": round(float(np.median(np.abs(prior))), 3),
                "refined_abs_log_error": round(float(np.median(np.abs(post))), 3),
                "prior_ratio": round(float(np.exp(np.median(prior))), 3),
                "refined_ratio": round(float(np.exp(np.median(post))), 3),
                "E_measured_over_predicted": round(float(np.median(g.E_star_measured_kPa / g.E_star_hat_kPa)), 3),
            }
        )
    return pd.DataFrame(records)


def in_hand_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Per arm that decides in hand (`v2f-probe`): the fruits vision refused and the probe touched, how many of
    them it then placed intact, and of every fruit its in-hand decision let go (released or set aside), how many the
    closing had already damaged (the probe's damage)."""
    if "probed" not in rows:
        return pd.DataFrame()
    records = []
    for arm, group in rows[rows.policy.str.startswith("v2f-probe")].groupby("arm", observed=True):
        probed, let_go = group[group.probed.fillna(False).astype(bool)], group[group.outcome.isin(IN_HAND_REFUSALS)]
        records.append(
            {
                "arm": str(arm),
                "n": len(group),
                "probed": len(probed),
                "probed and placed intact": int(probed.success.sum()),
                "released": int((group.outcome == "released").sum()),
                "set aside": int((group.outcome == "set aside").sum()),
                "damaged by the closing, then let go": int(let_go.damage.sum()),
                "damaged": int(group.damage.sum()),
            }
        )
    return pd.DataFrame(records)


def front_points(rows: pd.DataFrame) -> list[dict]:
    """One point per (success, damage) position of the front: the arms that share it, their rates and intervals, and
    their median cycle times of placed fruits (the marker's size)."""
    points: dict[tuple[int, int, int], dict] = {}
    for arm, group in rows.groupby("arm", observed=True):
        n, s, d = len(group), int(group.success.sum()), int(group.damage.sum())
        cycle = group.cycle_time_s[group.outcome == "placed"].median()
        point = points.setdefault(
            (s, d, n),
            {
                "arms": [],
                "n": n,
                "success": s / n,
                "damage": d / n,
                "cycles": [],
                "success_interval": wilson_interval(s, n),
                "damage_interval": wilson_interval(d, n),
            },
        )
        point["arms"].append(str(arm))
        point["cycles"].append(float(cycle) if np.isfinite(cycle) else np.nan)
    return list(points.values())


LABEL_OFFSETS_PT = [(8, 6), (8, -12), (-8, 6), (-8, -12), (8, 18), (-8, 18), (8, -24), (-8, -24)]


def place_labels(ax, points: list[dict]) -> list:
    """A text per point naming its arms, at the first offset (a widening ring) where it overlaps no label placed
    before it and no marker: the labels name the markers, so no legend covers them."""
    renderer = ax.figure.canvas.get_renderer()
    markers = [ax.transData.transform((p["success"], p["damage"])) for p in points]
    rings = [(dx, dy + 36 * k * (1 if dy > 0 else -1)) for k in range(6) for dx, dy in LABEL_OFFSETS_PT]
    placed, texts = [], []
    for point in sorted(points, key=lambda p: (-p["success"], p["damage"])):
        for dx, dy in rings:
            text = ax.annotate(
                ", ".join(point["arms"]),
                (point["success"], point["damage"]),
                xytext=(dx, dy),
                textcoords="offset points",
                fontsize=6,
                ha="left" if dx > 0 else "right",
                arrowprops={"arrowstyle": "-", "lw": 0.4, "color": "0.5"},
            )
            box = text.get_window_extent(renderer)
            if not any(box.overlaps(other) for other in placed) and not any(box.contains(*m) for m in markers):
                break
            text.remove()
        else:  # no offset clears: on the point itself
            text = ax.annotate(", ".join(point["arms"]), (point["success"], point["damage"]), fontsize=6)
            box = text.get_window_extent(renderer)
        placed.append(box)
        texts.append(text)
    return texts


def policy_figure(rows: pd.DataFrame, out: Path) -> Path:
    """The front: damage against success per policy and rig, with Wilson 95 % intervals on both axes, every point
    labelled with the arms on it, and the marker's area growing with the median cycle time of its placed fruits."""
    import matplotlib.pyplot as plt

    points = front_points(rows)
    fig, ax = plt.subplots(figsize=(7.5, 5))
    finite = [c for p in points for c in p["cycles"] if np.isfinite(c)]
    shortest = min(finite, default=1.0)
    for point in points:
        s, d = point["success"], point["damage"]
        (s_lo, s_hi), (d_lo, d_hi) = point["success_interval"], point["damage_interval"]
        ax.errorbar(s, d, xerr=[[s - s_lo], [s_hi - s]], yerr=[[d - d_lo], [d_hi - d]], fmt="none", lw=0.6, capsize=2)
        cycles = [c for c in point["cycles"] if np.isfinite(c)]
        cycle = float(np.median(cycles)) if cycles else shortest
        ax.scatter([s], [d], s=30 * (cycle / shortest) ** 2, alpha=0.6, edgecolors="k", linewidths=0.5)
    ax.set_xlabel("success rate")
    ax.set_ylabel("damage rate")
    ax.set_xlim(-0.05, 1.3)  # room on the right for the labels of the best points
    ax.set_ylim(-0.05, max(0.2, max(p["damage_interval"][1] for p in points) * 1.15))
    ax.axhline(DAMAGE_CEILING, color="0.6", lw=0.6, ls=":")
    ax.set_title("Front: damage against success (95 % Wilson intervals; marker area ~ cycle time squared)", fontsize=8)
    fig.tight_layout()
    fig.canvas.draw()
    place_labels(ax, points)
    path = out / "policies.png"
    save_figure(fig, path)
    return path


def cell_heatmap(rows: pd.DataFrame, out: Path) -> Path:
    """Success and damage per arm (rows) and cell (columns), the rate written in each square."""
    import matplotlib.pyplot as plt

    rows = rows.assign(cell=rows.cultivar + "\n" + rows.hydration)
    tables = {
        name: rows.pivot_table(index="arm", columns="cell", values=name, aggfunc="mean", observed=True)
        for name in ("success", "damage")
    }
    arms, cells = tables["success"].index, tables["success"].columns
    # Sized so that the 9-pt numbers stay about 10 px high with the figure shown 1366 px wide.
    fig, axes = plt.subplots(1, 2, figsize=(3.0 + 1.5 * len(cells), 1.6 + 0.42 * len(arms)), sharey=True)
    for ax, (name, table), cmap in zip(axes, tables.items(), ("Greens", "Reds"), strict=True):
        values = table.to_numpy(float)
        ax.imshow(values, cmap=cmap, vmin=0.0, vmax=1.0, aspect="auto")
        for (i, j), v in np.ndenumerate(values):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=9, color="k" if v < 0.6 else "w")
        ax.set_xticks(range(len(cells)), list(cells), fontsize=8)
        ax.set_yticks(range(len(arms)), [str(a) for a in arms], fontsize=8)
        ax.set_title(name, fontsize=10)
    fig.tight_layout()
    path = out / "policy_cells.png"
    save_figure(fig, path)
    return path


PHASE_GROUPS = {  # the stacked bar's segments: the controller's phases (CYCLE_PHASES), grouped
    "perceive and predict": ("perceive", "predict"),
    "approach": ("approach",),
    "close": ("close",),
    "lift, transport, place": ("lift", "transport", "place"),
    "release": ("release",),
    "retreat and home": ("retreat", "home"),
}


def phase_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Per arm, the mean seconds of each phase group over its placed fruits, and their sum (empty for rows from
    before the breakdown)."""
    placed = rows[rows.outcome == "placed"]
    records = []
    for arm, group in placed.groupby("arm", observed=True):
        seconds = {
            label: round(float(sum(group[f"phase_{p}_s"].fillna(0.0).mean() for p in phases)), 2)
            for label, phases in PHASE_GROUPS.items()
            if all(f"phase_{p}_s" in group for p in phases)
        }
        if seconds:
            records.append({"arm": str(arm), "placed": len(group), **seconds, "sum": round(sum(seconds.values()), 2)})
    return pd.DataFrame(records)


def phase_figure(table: pd.DataFrame, out: Path) -> Path:
    """A stacked bar of the phase groups' mean seconds per arm (placed fruits)."""
    import matplotlib.pyplot as plt

    labels = [c for c in PHASE_GROUPS if c in table]
    fig, ax = plt.subplots(figsize=(7.5, 1.4 + 0.45 * len(table)))
    left = np.zeros(len(table))
    for label in labels:
        ax.barh(table.arm, table[label], left=left, label=label)
        left += table[label].to_numpy(float)
    for i, total in enumerate(left):
        ax.text(total + 0.05, i, f"{total:.2f} s", va="center", fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0, float(left.max()) * 1.15 if len(left) else 1.0)
    ax.set_xlabel("mean seconds per placed fruit")
    ax.tick_params(labelsize=8)
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.35 if len(table) < 4 else -0.15))
    ax.set_title("Cycle time by phase (placed fruits)", fontsize=10)
    fig.tight_layout()
    path = out / "phases.png"
    save_figure(fig, path)
    return path


def campaign_figures(rows: pd.DataFrame, out: Path) -> list[tuple[str, Path]]:
    import matplotlib.pyplot as plt

    figures = [
        ("Front: damage against success per policy and rig", policy_figure(rows, out)),
        ("Success and damage per policy and cell", cell_heatmap(rows, out)),
    ]
    by_sf = rows[rows.policy == rows.policy.iloc[0]].groupby("safety_factor")[list(OUTCOMES)].mean()
    fig, ax = plt.subplots(figsize=(5, 3.2))
    for column, style in (("success", "o-"), ("damage", "s--"), ("slip", "^:"), ("refused", "x-.")):
        ax.plot(by_sf.index, by_sf[column], style, label=column)
    ax.set_xlabel("safety factor (F_set / lower-bound F_y)")
    ax.set_ylabel("rate")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=8)
    ax.set_title(f"{rows.policy.iloc[0]}: success, damage and slip against the safety factor", fontsize=9)
    path = out / "campaign_safety_factor.png"
    save_figure(fig, path)
    figures.append(("Success and damage against the safety factor", path))

    # The envelope as the model sees it: one point per fruit (the reference policy's, with true assumptions).
    seen = rows[(rows.policy == rows.policy.iloc[0]) & (rows.assumption_error == "none")]
    cells = seen.dropna(subset=["F_y_N", "F_slip_N"]).groupby(["cultivar", "hydration"])
    fig, ax = plt.subplots(figsize=(5, 4))
    markers = {"Dried": "s", "Moistened": "^", "Normal": "o"}
    for (cultivar, hydration), cell in cells:
        ax.scatter(
            cell.F_slip_N, cell.F_y_N, marker=markers.get(hydration, "o"), s=18, label=f"{cultivar} / {hydration}"
        )
    values = seen[["F_y_N", "F_slip_N"]].to_numpy(float)
    values = values[np.isfinite(values) & (values > 0)]
    # Log axes on the points' own span: F_slip lies near 0.05 N and F_y near 1 N, so linear axes hide both.
    low, high = (float(values.min()) / 1.5, float(values.max()) * 1.5) if values.size else (0.01, 10.0)
    line = np.geomspace(low, high, 50)
    ax.plot(line, line, "k:", lw=0.8, label="F_y = F_slip")
    ax.plot(line, 1.5 * line, "k--", lw=0.6, label="F_y = 1.5 F_slip")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(low, high)
    ax.set_ylim(low, high)
    ax.set_xlabel("Coulomb minimum F_slip (N)")
    ax.set_ylabel("predicted bioyield force F_y (N)")
    ax.set_title("Grasp envelope per fruit, by cultivar and hydration", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    path = out / "envelope.png"
    save_figure(fig, path)
    figures.append(("Envelope: Coulomb minimum against bioyield force", path))
    return figures


def _cell_table(rows: pd.DataFrame) -> pd.DataFrame:
    g = rows.groupby(["cultivar", "hydration"])
    return (
        pd.DataFrame(
            {
                "n": g.size(),
                "success": g.success.mean(),
                "refused": g.outcome.apply(lambda o: (o == "refused").mean()),
                "damage": g.damage.mean(),
                "slip": g.slip.mean(),
                "residual_mm": g.residual_mm.median(),
                "force_error_N": g.force_error_N.median(),
            }
        )
        .round(3)
        .reset_index()
    )


def campaign_sections(rows: pd.DataFrame, out: Path) -> list[tuple[str, str, list[tuple[str, Path]]]]:
    figs = campaign_figures(rows, out)
    arms = _arm_keys(rows)
    rate = "rate [95 % Wilson interval]"
    text = (
        f"{len(rows)} rollouts, {rows.groupby(['cultivar', 'hydration', 'k']).ngroups} fruits; each cell: {rate}; "
        "refused counts a release in hand.\n\n" + markdown_table(policy_table(rows, arms))
    )
    sections = [("Campaign: policies compared", text, figs[:1])]
    sections.append(
        (
            "Policies per cell",
            f"{len(rows.arm.cat.categories)} arms x {rows.groupby(['cultivar', 'hydration']).ngroups} cells: the "
            "heatmap, then the numbers.\n\n" + markdown_table(policy_table(rows, ["cultivar", "hydration", *arms])),
            figs[1:2],
        )
    )
    paired = paired_table(rows)
    if len(paired):
        sections.append(
            (
                "Paired against v2f",
                "Same fruit, same condition: saved = placed intact where v2f damaged or dropped it; lost = the "
                "reverse; of the fruits v2f left unplaced and unharmed (refused, released, aborted), gained = placed "
                "intact, harmed = damaged or dropped.\n\n" + markdown_table(paired),
                [],
            )
        )
    refinement = refinement_table(rows)
    if len(refinement):
        sections.append(
            (
                "In-hand refinement: F_y against the twin's truth",
                "Median |log(F_y estimate / true F_y)| of the vision prior and of the refined posterior (v2f-refine), "
                "and the median ratios.\n\n" + markdown_table(refinement),
                [],
            )
        )
    in_hand = in_hand_table(rows)
    if len(in_hand):
        sections.append(
            (
                "In-hand decisions",
                "Fruits vision refused for their envelope are touched and probed below the Coulomb minimum and their "
                "set-point; every fruit's bound follows the stiffness measured in hand. A fruit let go (released, or "
                "set aside: its stiffness outside the calibration) counts as refused, and as damaged if the closing "
                "had already passed its bioyield.\n\n" + markdown_table(in_hand),
                [],
            )
        )
    phases = phase_table(rows)
    if len(phases):
        sections.append(
            (
                "Cycle time by phase",
                "Mean simulated seconds of each phase per placed fruit, from perception until the arm is home "
                "(the cycle time).\n\n" + markdown_table(phases),
                [("Cycle time by phase", phase_figure(phases, out))],
            )
        )
    reference = rows[(rows.policy == rows.policy.iloc[0]) & (rows.assumption_error == "none")]
    sections.append((f"Campaign cells ({rows.policy.iloc[0]})", markdown_table(_cell_table(reference)), figs[2:]))
    return sections


def build_report(run_dir: Path) -> tuple[Path, Path]:
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: no such run directory")
    sections: list[tuple[str, str, list[tuple[str, Path]]]] = []  # (title, markdown table, figures)
    table1 = _find(run_dir, "table1.md")
    if table1:
        figs = [("Fold summary", p) for p in [_find(run_dir, "fold_summary.png")] if p]
        sections.append(("Table I: V2F against the baselines (GroupKFold)", _text(table1), figs))
    ablation = _find(run_dir, "ablation.csv")
    if ablation:
        figs = [("Alpha ablation", p) for p in [_find(run_dir, "alpha_ablation.png")] if p]
        sections.append(("Alpha ablation", markdown_table(_table(ablation).round(3)), figs))
    table3 = _find(run_dir, "table3.csv")
    if table3:
        figs = [("Force traces", p) for p in [_find(run_dir, "force_traces.png")] if p]
        sections.append(("Table III analogue (twin)", markdown_table(_table(table3)), figs))
    results = _find(run_dir, "results.jsonl")
    if results:
        from v2f.campaign.runner import read_results

        records = read_results(results)  # every row has every column: the row format says so
        if records:
            sections += campaign_sections(campaign_rows(records), results.parent)
    recordings = sorted(run_dir.rglob("*.rrd"))
    if not sections and not recordings:
        raise InputError(f"{run_dir}: nothing to report (no table1.md, ablation.csv, table3.csv, results.jsonl, .rrd)")
    md = [f"# V2F report: {run_dir.name}", ""]
    body = [f"<h1>V2F report: {html.escape(run_dir.name)}</h1>"]
    for title, table, figures in sections:
        md += [f"## {title}", "", table, ""]
        body += [f"<h2>{html.escape(title)}</h2>", _markdown_table_to_html(table)]
        for caption, path in figures:
            rel = path.relative_to(run_dir)
            md += [f"![{caption}]({rel})", ""]
            data = base64.b64encode(path.read_bytes()).decode()
            body.append(
                f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>"
            )
    if recordings:
        md += ["## Recordings", ""] + [
            f"- [{p.relative_to(run_dir)}]({p.relative_to(run_dir)}) (open with `rerun {p.relative_to(run_dir)}`)"
            for p in recordings
        ]
        body.append(
            "<h2>Recordings</h2><ul>"
            + "".join(
                f'<li><a href="{html.escape(str(p.relative_to(run_dir)))}">{html.escape(str(p.relative_to(run_dir)))}'
                "</a></li>"
                for p in recordings
            )
            + "</ul>"
        )
    style = (
        "body{font-family:sans-serif;max-width:60em;margin:2em auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 6px;font-size:90%}img{max-width:100%}"
    )
    page = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>V2F report</title><style>{style}</style>"
        f"</head><body>{''.join(body)}</body></html>\n"
    )
    md_path, html_path = run_dir / "report.md", run_dir / "report.html"
    atomic_write_text(md_path, "\n".join(md) + "\n")
    atomic_write_text(html_path, page)
    return html_path, md_path


def _markdown_table_to_html(text: str) -> str:
    """Markdown pipe tables (and plain paragraphs) as HTML."""
    out, table = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if not all(set(c) <= set("-: ") for c in cells):
                table.append(cells)
            continue
        if table:
            head, *rest = table
            out.append(
                "<table><tr>"
                + "".join(f"<th>{html.escape(c)}</th>" for c in head)
                + "</tr>"
                + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rest)
                + "</table>"
            )
            table = []
        if line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    return "".join(out)


def markdown_table(frame: pd.DataFrame) -> str:
    header = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    rows = ["| " + " | ".join(_cell_text(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *rows])


def _cell_text(value) -> str:
    """A table cell: a value that could not be computed (None, NaN) reads "-"."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return str(value)
