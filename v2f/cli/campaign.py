"""`v2f campaign` (a resumable grid of randomised rollouts) and `v2f report` (its HTML and markdown report)."""

from __future__ import annotations

import argparse
from pathlib import Path

from v2f.cli.options import add_config, add_out, declare_output, number

MAX_WORKERS = 256  # processes (or Ray CPUs) a campaign asks for: beyond a big node, a typo


def add_campaign(sub) -> None:
    camp = sub.add_parser("campaign", help="a grid of rollouts with domain randomisation; resumable")
    add_config(camp, "TOML with a [campaign] table", required=True)
    camp.add_argument("--workers", type=number(int, 1, MAX_WORKERS), default=1)
    camp.add_argument(
        "--ray",
        metavar="local|auto|ADDRESS",
        help="run on Ray: local starts an instance here, auto joins the running cluster",
    )
    add_out(camp, "run directory (default runs/NAME)", required=False)
    camp.add_argument("--limit", type=number(int, 0, 10**9), help="stop after this many new rollouts (resume later)")
    camp.set_defaults(func=cmd_campaign)


def add_report(sub) -> None:
    report = sub.add_parser("report", help="HTML and markdown report of a run directory")
    report.add_argument("run_dir", type=Path)
    declare_output(report, "run_dir", "RUN_DIR", "directory")  # report.html, report.md and figures go in it
    report.set_defaults(func=cmd_report)


def add_pick_default(sub) -> None:
    rule = sub.add_parser(
        "pick-default", help="the default-policy rule over campaigns at two or more seeds (the worst seed decides)"
    )
    rule.add_argument("run_dirs", type=Path, nargs="+", metavar="RUN_DIR", help="campaign run directories")
    rule.add_argument("--out", type=Path, required=True, help="directory for default_rule.md and default_rule.csv")
    declare_output(rule, "out", "--out", "directory")
    rule.set_defaults(func=cmd_pick_default)


def cmd_pick_default(args: argparse.Namespace) -> int:
    from v2f.campaign.rule import write_rule

    _, text = write_rule(args.run_dirs, args.out)
    print(text, end="")
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    from v2f.campaign.plan import CampaignConfig, plan
    from v2f.campaign.runner import run_campaign

    campaign = CampaignConfig.from_toml(args.config)
    out = args.out or Path("runs") / campaign.name
    rows = run_campaign(campaign, out, args.workers, args.ray, args.limit)
    total = len(plan(campaign))
    done = {r["rollout_id"] for r in rows}
    rate = sum(r["success"] for r in rows) / max(len(rows), 1)
    print(f"{campaign.name}: {len(done)}/{total} rollouts in {out / 'results.jsonl'}, success {rate:.3f}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from v2f.campaign.report import build_report

    html_path, md_path = build_report(args.run_dir)
    print(f"wrote {html_path} and {md_path}")
    return 0
