"""A family of foreign labs in the paper's schema: test and benchmark fixtures, not the product's lab.

Each lab draws its fruits from its own seeded generator and follows its own constitutive law, so a model that only
fits the project's virtual lab shows up here. Units are the paper's (cm, cm^2, cm^3, kPa, percent).

- `power_lab`: a multiplicative law with exponents other than Hertz's, a cultivar x hydration interaction in E and a
  bioyield pressure that does not follow E; log-normal noise; 9 unbalanced groups (20-80 rows).
- `skin_lab`: Hertzian flesh plus a skin-tension term and a pit that stiffens deep compressions; heteroscedastic,
  heavy-tailed (Student t, 3 degrees of freedom) noise and 3 % gross outliers; 9 unbalanced groups.
- `six_group_lab`: only 6 groups (no Moistened dates); an additive, not multiplicative, law with an offset per group
  and a cultivar x hydration interaction; noise in kPa, not relative.
- `loglinear_lab`: an exactly log-linear law with known coefficients and additive group effects, for recovery tests.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

CULTIVARS = ("Ajwa", "Barhi", "Sagai")
WIDTH_CM = {"Ajwa": 2.8, "Barhi": 2.7, "Sagai": 2.45}
ASPECT = {"Ajwa": 1.25, "Barhi": 1.3, "Sagai": 1.55}
SIZE = {"Dried": 0.93, "Moistened": 1.04, "Normal": 1.0}
LOG_E_CULTIVAR = {"Ajwa": 0.0, "Barhi": -0.2, "Sagai": 0.3}
LOG_E_HYDRATION = {"Dried": 0.7, "Moistened": -0.45, "Normal": 0.0}
EPS_Y = {"Dried": 4.0, "Moistened": 7.5, "Normal": 5.5}


def _fruits(rng: np.random.Generator, groups: list[tuple[str, str]], sizes: list[int]) -> pd.DataFrame:
    """Geometry, eps_y and the true E and nu of every fruit, group by group."""
    parts = []
    for (cultivar, hydration), n in zip(groups, sizes, strict=True):
        width = WIDTH_CM[cultivar] * SIZE[hydration] * np.exp(rng.normal(0.0, 0.07, n))
        length = width * ASPECT[cultivar] * np.exp(rng.normal(0.0, 0.06, n))
        area = np.pi / 4.0 * width * length * np.clip(rng.normal(0.97, 0.01, n), 0.9, 1.0)
        parts.append(pd.DataFrame({
            "date_type": cultivar, "hydration_state": hydration, "Y0_cm": width, "Z0_cm": length, "A0_cm2": area,
            "V0_cm3": 2.0 / 3.0 * area * width, "eps_y": EPS_Y[hydration] * np.exp(rng.normal(0.0, 0.12, n)),
            "log_E": np.log(300.0) + LOG_E_CULTIVAR[cultivar] + LOG_E_HYDRATION[hydration] + rng.normal(0.0, 0.12, n),
            "nu": np.clip(rng.normal(0.4 - 0.04 * (hydration == "Dried"), 0.03, n), 0.25, 0.49),
        }))  # fmt: skip
    frame = pd.concat(parts, ignore_index=True)
    frame.insert(0, "sample_id", [f"L{i:05d}" for i in range(len(frame))])
    return frame


def _measured(frame: pd.DataFrame, stress_kpa: np.ndarray, rng: np.random.Generator) -> pd.DataFrame:
    """The schema's columns: E and nu as a lab measures them (with their own errors), the true E kept aside."""
    out = frame.drop(columns=["log_E"]).assign(
        E_kPa=np.exp(frame["log_E"] + rng.normal(0.0, 0.08, len(frame))),
        nu=np.clip(frame["nu"] + rng.normal(0.0, 0.01, len(frame)), 0.02, 0.49),
        stress_y_kPa=stress_kpa,
    )
    return out


def _all_groups(hydrations: tuple[str, ...]) -> list[tuple[str, str]]:
    return [(c, h) for c in CULTIVARS for h in hydrations]


def _sizes(rng: np.random.Generator, n_groups: int) -> list[int]:
    return [int(n) for n in rng.integers(20, 81, n_groups)]


def power_lab(seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng([seed, 1])
    groups = _all_groups(("Dried", "Moistened", "Normal"))
    f = _fruits(rng, groups, _sizes(rng, len(groups)))
    # Interaction: dried Sagai is much stiffer than the additive effects say, moistened Barhi softer.
    interaction = np.select([(f.date_type == "Sagai") & (f.hydration_state == "Dried"),
                             (f.date_type == "Barhi") & (f.hydration_state == "Moistened")], [0.35, -0.3], 0.0)  # fmt: skip
    f["log_E"] += interaction
    pressure = {"Ajwa": 1.0, "Barhi": 1.25, "Sagai": 0.8}  # bioyield that does not follow E, per cultivar
    log_stress = (np.log(0.03) + 0.75 * f.log_E + 1.0 * np.log(f.eps_y) - 0.4 * np.log(f.Y0_cm)
                  - 0.3 * np.log(f.A0_cm2) + np.log(f.date_type.map(pressure)))  # fmt: skip
    return _measured(f, np.exp(log_stress + rng.normal(0.0, 0.08, len(f))).to_numpy(), rng)


def skin_lab(seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng([seed, 2])
    groups = _all_groups(("Dried", "Moistened", "Normal"))
    f = _fruits(rng, groups, _sizes(rng, len(groups)))
    e_star = np.exp(f.log_E) / (1.0 - f.nu**2)
    delta = f.eps_y / 100.0 * f.Y0_cm
    flesh = 0.25 * 4.0 / 3.0 * e_star * np.sqrt(f.Y0_cm) * delta**1.5 / f.A0_cm2
    skin_tension = f.date_type.map({"Ajwa": 2.0, "Barhi": 4.0, "Sagai": 6.0}) * f.hydration_state.map(
        {"Dried": 1.6, "Moistened": 0.6, "Normal": 1.0}
    )
    skin = skin_tension * f.eps_y / 100.0 / f.Y0_cm * 10.0
    pit_gap = 0.3 * f.Y0_cm  # flesh over the pit, per side
    pit = 6.0 * np.clip(delta / 2.0 - 0.6 * pit_gap, 0.0, None) ** 2 * e_star / f.A0_cm2
    clean = (flesh + skin + pit).to_numpy()
    noise = 0.06 * clean**1.2 * rng.standard_t(3, len(f)) / np.sqrt(3.0)  # grows faster than the stress
    stress = clean + noise
    outliers = rng.random(len(f)) < 0.03
    stress[outliers] *= rng.choice([0.4, 2.5], outliers.sum())
    return _measured(f, np.clip(stress, 0.05 * clean, None), rng)


def six_group_lab(seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng([seed, 3])
    groups = _all_groups(("Dried", "Normal"))
    f = _fruits(rng, groups, _sizes(rng, len(groups)))
    offset = f.date_type.map({"Ajwa": 1.0, "Barhi": 0.6, "Sagai": 1.4})
    clean = (offset + 0.0016 * np.exp(f.log_E) * f.eps_y * (1.0 + 0.2 * (f.Z0_cm - 3.5))).to_numpy()
    return _measured(f, np.clip(clean + rng.normal(0.0, 0.25, len(f)), 0.1, None), rng)


LOGLINEAR_COEFFICIENTS = {"intercept": np.log(0.5), "Y0_cm": 0.5, "Z0_cm": -0.3, "A0_cm2": -1.0, "eps_y": 1.5}
LOGLINEAR_CULTIVAR = {"Ajwa": 0.0, "Barhi": -0.3, "Sagai": 0.25}
LOGLINEAR_HYDRATION = {"Dried": 0.6, "Moistened": -0.5, "Normal": 0.0}


def loglinear_lab(seed: int = 0, noise: float = 0.05) -> pd.DataFrame:
    """log stress = intercept + sum_k b_k log x_k + cultivar + hydration + N(0, noise^2), coefficients above."""
    rng = np.random.default_rng([seed, 4])
    groups = _all_groups(("Dried", "Moistened", "Normal"))
    f = _fruits(rng, groups, _sizes(rng, len(groups)))
    log_stress = LOGLINEAR_COEFFICIENTS["intercept"] + f.date_type.map(LOGLINEAR_CULTIVAR)
    log_stress = log_stress + f.hydration_state.map(LOGLINEAR_HYDRATION)
    for column in ("Y0_cm", "Z0_cm", "A0_cm2", "eps_y"):
        log_stress = log_stress + LOGLINEAR_COEFFICIENTS[column] * np.log(f[column])
    return _measured(f, np.exp(log_stress + rng.normal(0.0, noise, len(f))).to_numpy(), rng)


FAMILY: dict[str, Callable[[int], pd.DataFrame]] = {
    "power": power_lab,
    "skin": skin_lab,
    "six groups": six_group_lab,
}
