"""The rule that picks the default policy, over campaigns at different seeds (`v2f pick-default`).

Every arm that ran at every seed is a candidate, except those that read the twin's truth (the oracle). It is
eligible when at every seed it damaged at most DAMAGE_CEILING of its fruits and let none slip: the
worst seed decides, not the mean, so a policy that damages 1 fruit in 20 at one seed is not a default however well
it did at the others. Among the eligible, the highest worst-seed success wins, ties to the shorter mean cycle of the
placed fruits. Fruits per hour are reported against `v2f` at the same seed.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from v2f.campaign.report import DAMAGE_CEILING, REFERENCE, campaign_rows, fruits_per_hour, markdown_table
from v2f.campaign.runner import CAMPAIGN_FORMAT, RESULTS, read_results
from v2f.control.policy import resolve_policy
from v2f.errors import InputError
from v2f.io import atomic_write


def read_campaigns(run_dirs: list[Path]) -> dict[int, pd.DataFrame]:
    """Each campaign's rows by its seed (two campaigns at one seed are refused)."""
    campaigns: dict[int, pd.DataFrame] = {}
    for run_dir in run_dirs:
        plan_file = run_dir / CAMPAIGN_FORMAT.file
        if not plan_file.is_file():
            raise InputError(f"{run_dir}: no {CAMPAIGN_FORMAT.file}: not a campaign's run directory")
        seed = int(CAMPAIGN_FORMAT.read(plan_file)["seed"])
        records = read_results(run_dir / RESULTS)
        if not records:
            raise InputError(f"{run_dir}: no rows in {RESULTS}: nothing of the campaign ran yet")
        if seed in campaigns:
            raise InputError(f"{run_dir}: a second campaign at seed {seed}; the rule needs different seeds")
        campaigns[seed] = campaign_rows(records)
    if len(campaigns) < 2:
        raise InputError("pick-default: needs campaigns at two or more seeds (the worst seed decides)")
    return campaigns


def rule_table(campaigns: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """Per arm that ran at every seed: each seed's success, damaged, slipped and fruits per hour (and its ratio to
    v2f's), the worst seed's success and damage, and whether the arm is eligible."""
    arms = set.intersection(*(set(map(str, rows.arm)) for rows in campaigns.values()))
    records = []
    for arm in sorted(arms, key=lambda a: list(next(iter(campaigns.values())).arm.cat.categories).index(a)):
        record: dict = {"arm": arm}
        worst_success, worst_damage, slipped, cycles = 1.0, 0.0, 0, []
        for seed, rows in campaigns.items():
            group, reference = rows[rows.arm == arm], rows[rows.arm == REFERENCE]
            n, damaged, slips = len(group), int(group.damage.sum()), int(group.slip.sum())
            rate = fruits_per_hour(group)
            base = fruits_per_hour(reference) if len(reference) else None
            record |= {
                f"{seed}: success": round(float(group.success.mean()), 3),
                f"{seed}: damaged": f"{damaged}/{n}",
                f"{seed}: slipped": slips,
                f"{seed}: fruits/hour": rate,
                f"{seed}: x v2f": round(rate / base, 2) if rate and base else None,
            }
            worst_success = min(worst_success, float(group.success.mean()))
            worst_damage = max(worst_damage, damaged / n)
            slipped += slips
            cycles += list(group.cycle_time_s[group.outcome == "placed"].dropna())
        # The oracle reads the twin's truth: a reference, never a default.
        first = next(iter(campaigns.values()))
        policy = resolve_policy(str(first.policy[first.arm == arm].iloc[0]))
        eligible = worst_damage <= DAMAGE_CEILING and slipped == 0 and not policy.needs_truth
        mean_cycle = round(sum(cycles) / len(cycles), 2) if cycles else None
        records.append(
            record
            | {
                "worst success": round(worst_success, 3),
                "worst damage": round(worst_damage, 3),
                "cycle (s)": mean_cycle,
                "eligible": eligible,
            }
        )
    return pd.DataFrame(records)


def pick(table: pd.DataFrame) -> str | None:
    """The eligible arm with the highest worst-seed success, ties to the shorter cycle; None when none is eligible."""
    eligible = table[table.eligible]
    if not len(eligible):
        return None
    best = eligible.assign(cycle=eligible["cycle (s)"].fillna(float("inf")))
    return str(best.sort_values(["worst success", "cycle"], ascending=[False, True]).iloc[0].arm)


def write_rule(run_dirs: list[Path], out: Path) -> tuple[str | None, str]:
    """Apply the rule to the campaigns in `run_dirs`; write default_rule.md and default_rule.csv into `out`."""
    table = rule_table(read_campaigns(run_dirs))
    choice = pick(table)
    verdict = f"The rule picks `{choice}`." if choice else "No arm is eligible: the rule picks none."
    text = (
        f"Campaigns {', '.join(str(p) for p in run_dirs)}. Eligible: at every seed at most "
        f"{DAMAGE_CEILING:.0%} damaged and none slipped; then the highest worst-seed success, ties to the shorter "
        f"cycle.\n\n{markdown_table(table)}\n\n{verdict}\n"
    )
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "default_rule.md", lambda tmp: tmp.write_text(text, encoding="utf-8"))
    atomic_write(out / "default_rule.csv", lambda tmp: table.to_csv(tmp, index=False))
    return choice, text
