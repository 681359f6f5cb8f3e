"""The one-fruit query of `v2f predict`: the input row from a measurement or its sizes, and the eps_y prior that
fills the strain at bioyield when none was measured."""

from __future__ import annotations

import math

from v2f.errors import InputError
from v2f.lab.priors import check_group
from v2f.model.eps_prior import prior_eps_y
from v2f.model.features import fruit_row
from v2f.physics.geometry import paper_volume

SIZES = ("Y0_cm", "Z0_cm", "A0_cm2")


def query_row(
    cultivar: str,
    hydration: str,
    measured: dict[str, float] | None,
    y0_cm: float | None,
    z0_cm: float | None,
    a0_cm2: float | None,
    eps_y_percent: float | None,
    prior: dict | None,
) -> dict:
    """The model's input row: sizes from a `v2f vision measure` result (already parsed), else from Y0, Z0, A0 (cm, cm^2);
    V0 = 2/3 A0 Y0 unless measured; eps_y as given, else the prior's group median, else its cultivar median."""
    check_group(cultivar, hydration)
    row: dict = {}
    if measured is not None:
        row |= measured
    else:
        flags = (("--y0", y0_cm), ("--z0", z0_cm), ("--a0", a0_cm2))
        missing = [flag for flag, value in flags if value is None]
        if missing:
            raise InputError(f"{', '.join(missing)}: required without --measurement")
        row |= {"Y0_cm": y0_cm, "Z0_cm": z0_cm, "A0_cm2": a0_cm2}
    for key in SIZES:
        value = row[key]
        if not isinstance(value, int | float) or not value > 0 or not math.isfinite(value):
            raise InputError(f"{key}: must be a positive finite number, got {value!r}")
    volume = row.get("V0_cm3", float(paper_volume(row["A0_cm2"], row["Y0_cm"])))
    if eps_y_percent is not None:
        if not eps_y_percent > 0:
            raise InputError(f"--eps-y: must be a positive percentage, got {eps_y_percent}")
        eps_y = eps_y_percent
    else:
        eps_y = prior_eps_y(prior, cultivar, hydration)
    return fruit_row(cultivar, hydration, row["Y0_cm"], row["Z0_cm"], row["A0_cm2"], volume, eps_y)
