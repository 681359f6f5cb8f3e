"""The paper's input vector x = [Y0, Z0, A0, V0, onehot(DT), onehot(HS), eps_y], with Ajwa and Dried dropped."""

from __future__ import annotations

import numpy as np
import pandas as pd

from v2f.errors import InputError
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES

GEOMETRY = ("Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3")
FEATURE_NAMES = (*GEOMETRY, "DT_Barhi", "DT_Sagai", "HS_Moistened", "HS_Normal", "eps_y")
INPUT_COLUMNS = ("date_type", "hydration_state", *GEOMETRY, "eps_y")
TARGET = "stress_y_kPa"


def fruit_row(
    cultivar: str, hydration: str, y0_cm: float, z0_cm: float, a0_cm2: float, v0_cm3: float, eps_y: float
) -> dict:
    """The model's input for one fruit, keyed by INPUT_COLUMNS."""
    return {
        "date_type": cultivar,
        "hydration_state": hydration,
        "Y0_cm": y0_cm,
        "Z0_cm": z0_cm,
        "A0_cm2": a0_cm2,
        "V0_cm3": v0_cm3,
        "eps_y": eps_y,
    }


def check_columns(frame: pd.DataFrame, columns: tuple[str, ...], source: str) -> None:
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise InputError(f"{source}: missing feature(s) {', '.join(missing)}")
    for c in columns:
        values = frame[c]
        if c in ("date_type", "hydration_state"):
            levels = CULTIVARS if c == "date_type" else HYDRATION_STATES
            unknown = sorted(set(values.astype(str)) - set(levels))
            if unknown:
                raise InputError(
                    f"{source}: {c} has unknown category {unknown[0]!r} (expected one of {', '.join(levels)})"
                )
            continue
        numeric = pd.to_numeric(values, errors="coerce").to_numpy(float)
        bad = ~np.isfinite(numeric)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"{source}: feature {c} is missing or not a finite number in row {row} ({values.iloc[row]!r})"
            )
        if (numeric <= 0).any():
            row = int(np.flatnonzero(numeric <= 0)[0])
            raise InputError(f"{source}: feature {c} must be positive, row {row} has {numeric[row]}")


def feature_matrix(frame: pd.DataFrame, source: str = "data") -> np.ndarray:
    """x for every row, in FEATURE_NAMES order; bad or missing inputs raise InputError naming the feature."""
    check_columns(frame, INPUT_COLUMNS, source)
    dt, hs = frame["date_type"].astype(str), frame["hydration_state"].astype(str)
    columns = [pd.to_numeric(frame[c]).to_numpy(float) for c in GEOMETRY]
    columns += [(dt == "Barhi").to_numpy(float), (dt == "Sagai").to_numpy(float)]
    columns += [(hs == "Moistened").to_numpy(float), (hs == "Normal").to_numpy(float)]
    columns.append(pd.to_numeric(frame["eps_y"]).to_numpy(float))
    return np.column_stack(columns)


def groups_of(frame: pd.DataFrame) -> np.ndarray:
    """The paper's group label g = (date_type, hydration_state)."""
    return (frame["date_type"].astype(str) + "/" + frame["hydration_state"].astype(str)).to_numpy()
