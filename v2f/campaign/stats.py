"""The statistics a campaign report needs: binomial intervals and paired comparisons of policies."""

from __future__ import annotations

import math

import pandas as pd

Z95 = 1.959963984540054  # two-sided 95 % normal quantile
PAIR_KEYS = ["cultivar", "hydration", "k", "safety_factor", "assumption_error"]  # one fruit under one condition


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927); (0, 1) without trials."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # The interval always holds p; the min/max keep that true through rounding at p = 0 or 1.
    return min(max(centre - half, 0.0), p), max(min(centre + half, 1.0), p)


def rate_with_interval(flags: pd.Series) -> str:
    """'rate [low, high]' of a boolean column, with its Wilson 95 % interval."""
    k, n = int(flags.sum()), int(flags.size)
    lo, hi = wilson_interval(k, n)
    return f"{k / n if n else float('nan'):.3f} [{lo:.2f}, {hi:.2f}]"


def paired_against(rows: pd.DataFrame, policy: str, reference: str) -> dict:
    """Fruits met by both policies under the same condition: how many `policy` placed intact where `reference`
    damaged or dropped them (saved), and the reverse (lost); of the fruits `reference` left unplaced and unharmed
    (refused, released in hand or aborted), how many `policy` placed intact (gained) and damaged or dropped (harmed)."""
    failed = rows.damage.fillna(False).astype(bool) | rows.slip.fillna(False).astype(bool)
    frame = rows.assign(failed=failed)
    a = frame[frame.policy == policy].set_index(PAIR_KEYS)
    b = frame[frame.policy == reference].set_index(PAIR_KEYS)
    both = a.index.intersection(b.index)
    a, b = a.loc[both], b.loc[both]
    a_success, b_success = a.success.astype(bool), b.success.astype(bool)
    b_passed = ~b_success & ~b.failed
    return {
        "pairs": len(both),
        "saved": int((a_success & b.failed).sum()),
        "lost": int((b_success & a.failed).sum()),
        "both_success": int((a_success & b_success).sum()),
        "gained": int((a_success & b_passed).sum()),
        "harmed": int((a.failed & b_passed).sum()),
    }
