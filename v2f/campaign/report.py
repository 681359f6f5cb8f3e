"""`v2f report RUN_DIR`: a self-contained HTML report and a markdown one from whatever the run directory holds:
Table I and the fold summary (`v2f cv`), the alpha ablation (`v2f ablate-alpha`), Table III (`v2f demo`), a
campaign's success and damage against the safety factor, the envelope (Coulomb minimum against bioyield force per
cultivar and hydration), and links to the .rrd recordings."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import pandas as pd

from v2f.errors import InputError
from v2f.io import atomic_write_text
from v2f.plots import save_figure

REPORTED_COLUMNS = {
    "cultivar",
    "hydration",
    "safety_factor",
    "outcome",
    "success",
    "damage",
    "slip",
    "residual_mm",
    "force_error_N",
    "F_y_N",
    "F_slip_N",
}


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


def campaign_figures(rows: pd.DataFrame, out: Path) -> list[tuple[str, Path]]:
    import matplotlib.pyplot as plt

    figures = []
    rows = rows.assign(refused=rows.outcome == "refused")
    by_sf = rows.groupby("safety_factor")[["success", "damage", "slip", "refused"]].mean()
    fig, ax = plt.subplots(figsize=(5, 3.2))
    for column, style in (("success", "o-"), ("damage", "s--"), ("slip", "^:"), ("refused", "x-.")):
        ax.plot(by_sf.index, by_sf[column], style, label=column)
    ax.set_xlabel("safety factor (F_set / lower-bound F_y)")
    ax.set_ylabel("rate")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=8)
    ax.set_title("Campaign: success, damage and slip against the safety factor", fontsize=9)
    path = out / "campaign_safety_factor.png"
    save_figure(fig, path)
    figures.append(("Success and damage against the safety factor", path))

    cells = rows.dropna(subset=["F_y_N", "F_slip_N"]).groupby(["cultivar", "hydration"])[["F_y_N", "F_slip_N"]]
    medians = cells.median()
    fig, ax = plt.subplots(figsize=(5, 4))
    markers = {"Dried": "s", "Moistened": "^", "Normal": "o"}
    for (cultivar, hydration), row in medians.iterrows():
        ax.scatter(row.F_slip_N, row.F_y_N, marker=markers.get(hydration, "o"), s=40, label=f"{cultivar} / {hydration}")
    top = float(max(medians.max().max(), 0.1)) * 1.2
    ax.plot([0, top], [0, top], "k:", lw=0.8, label="F_y = F_slip")
    ax.set_xlabel("Coulomb minimum F_slip (N)")
    ax.set_ylabel("predicted bioyield force F_y (N)")
    ax.set_title("Grasp envelope per cultivar and hydration (medians)", fontsize=9)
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

        rows = pd.DataFrame(read_results(results))
        missing = sorted(REPORTED_COLUMNS - set(rows.columns)) if len(rows) else []
        if missing:
            raise InputError(f"{results}: rows without {', '.join(missing)}; not a campaign's results")
        if len(rows):
            figs = campaign_figures(rows, results.parent)
            text = (
                f"{len(rows)} rollouts; success {rows.success.mean():.3f}, damage {rows.damage.mean():.3f}, "
                f"slip {rows.slip.mean():.3f}.\n\n" + markdown_table(_cell_table(rows))
            )
            sections.append(("Campaign", text, figs))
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
    rows = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *rows])
