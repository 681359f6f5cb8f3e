"""The eps_y prior that predict, the controller and the environment fall back on when no strain is measured.

Built one way, here, at fit time and stored in the model artifact: the median eps_y (percent) of each
(date_type, hydration_state) group of the training data, with the cultivar's and the whole data's medians for a
fruit of a group the model never saw (the training domain refuses such a fruit anyway, `v2f.model.domain`; the
fallback only keeps the lookup total).
"""

from __future__ import annotations

import pandas as pd


def eps_y_prior(frame: pd.DataFrame) -> dict:
    """Median eps_y (percent) by group, by cultivar (over all hydration states) and over all training rows."""
    by_group = frame.groupby(["date_type", "hydration_state"])["eps_y"].median()
    by_cultivar = frame.groupby("date_type")["eps_y"].median()
    return {
        "by_group": {f"{c}/{h}": float(v) for (c, h), v in by_group.items()},
        "by_cultivar": {c: float(v) for c, v in by_cultivar.items()},
        "all": float(frame["eps_y"].median()),
    }


def with_prior_eps_y(frame: pd.DataFrame, prior: dict) -> pd.DataFrame:
    """`frame` as a camera-driven controller sees its fruits: every eps_y replaced by its group's prior."""
    pairs = zip(frame["date_type"].astype(str), frame["hydration_state"].astype(str), strict=True)
    return frame.assign(eps_y=[prior_eps_y(prior, c, h) for c, h in pairs])


def prior_eps_y(prior: dict, cultivar: str, hydration: str) -> float:
    """The prior eps_y (percent) of a fruit: its group's median, else its cultivar's, else the whole data's."""
    group = prior["by_group"].get(f"{cultivar}/{hydration}")
    if group is not None:
        return float(group)
    by_cultivar = prior["by_cultivar"]
    return float(by_cultivar[cultivar] if cultivar in by_cultivar else prior["all"])
