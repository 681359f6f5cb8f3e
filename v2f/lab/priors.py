"""Priors of the virtual lab, per cultivar and hydration state.

Sources: the length/width statistics of Barhi and Sagai are Koklu et al. (2021, Math. Probl. Eng. 2021:4793293); the
mean sizes are set so that the Normal-hydration projected areas match the paper's Table III (7.47, 7.12, 7.13 cm^2);
Ajwa's shape is an assumption (no Ajwa in Koklu's data). The moduli (0.16-0.8 MPa) sit at and below the low end of
Mohsenin's fruit-flesh range (0.3-3 MPa), since Tamr dates are soft (an assumption), and are higher when dried
(Kamal-Eldin 2020: drying raises firmness); Poisson ratios lie in 0.3-0.49. The bioyield pressures are calibrated
(`experiments/calibrate_lab.py`) so that the Normal-hydration yield forces F = sigma_y A0 order as in the paper's
Table III (Ajwa 1.25 N > Barhi 0.60 N > Sagai 0.30 N) and the dataset's stress spread is of the order of Table I's
mean-predictor RMSE (about 1.5 kPa). Everything not named above is an assumption.
"""

from __future__ import annotations

from dataclasses import dataclass

from v2f.errors import InputError

CULTIVARS: tuple[str, ...] = ("Ajwa", "Barhi", "Sagai")
HYDRATION_STATES: tuple[str, ...] = ("Dried", "Moistened", "Normal")


def check_group(cultivar: str, hydration: str, source: str = "") -> None:
    """InputError unless the lab knows the cultivar and the hydration state; the message names `source` (or
    --cultivar / --hydration)."""
    if cultivar not in CULTIVARS:
        raise InputError(f"{source or '--cultivar'}: unknown cultivar {cultivar!r} (known: {', '.join(CULTIVARS)})")
    if hydration not in HYDRATION_STATES:
        raise InputError(
            f"{source or '--hydration'}: unknown hydration state {hydration!r} (known: {', '.join(HYDRATION_STATES)})"
        )


@dataclass(frozen=True)
class ShapePrior:
    """Size and shape of a cultivar at Normal hydration (cm; CVs are fractions)."""

    width_cm: float
    aspect_ratio: float  # length / width
    aspect_ratio_sd: float
    width_cv: float
    length_cv: float
    length_width_corr: float
    area_factor: float  # measured A0 over the ellipse pi/4 Y0 Z0: taper and wrinkles (assumption)
    density_g_cm3: float  # whole fruit with pit (assumption, near Dairi's 0.97 g/cm^3)
    pit_width_fraction: float  # pit diameter over Y0 (assumption)


@dataclass(frozen=True)
class MechanicsPrior:
    """Mechanics of one cultivar x hydration group: means and coefficients of variation."""

    modulus_kpa: float  # relaxed Young's modulus E_inf
    modulus_cv: float
    poisson: float
    poisson_sd: float
    bioyield_pressure_kpa: float  # Hertz peak pressure at cell rupture
    bioyield_pressure_cv: float
    maxwell_ratio: float  # E_1 / E_inf
    relaxation_time_s: float
    skin_stiffness_n_per_m: float


SHAPES: dict[str, ShapePrior] = {
    "Ajwa": ShapePrior(2.80, 1.25, 0.08, 0.07, 0.07, 0.60, 0.97, 0.97, 0.36),
    "Barhi": ShapePrior(2.69, 1.29, 0.08, 0.076, 0.063, 0.61, 0.97, 0.99, 0.34),
    "Sagai": ShapePrior(2.46, 1.54, 0.13, 0.078, 0.100, 0.56, 0.97, 1.02, 0.32),
}

# Hydration scales the size (drying shrinks, soaking swells) and the density (assumption).
SIZE_SCALE: dict[str, float] = {"Dried": 0.94, "Moistened": 1.03, "Normal": 1.0}
DENSITY_SCALE: dict[str, float] = {"Dried": 1.06, "Moistened": 0.99, "Normal": 1.0}

MECHANICS: dict[tuple[str, str], MechanicsPrior] = {
    ("Ajwa", "Dried"): MechanicsPrior(600.0, 0.15, 0.36, 0.03, 78.9, 0.06, 0.4, 6.0, 60.0),
    ("Ajwa", "Moistened"): MechanicsPrior(200.0, 0.15, 0.44, 0.03, 26.21, 0.06, 0.7, 4.0, 30.0),
    ("Ajwa", "Normal"): MechanicsPrior(300.0, 0.15, 0.41, 0.03, 39.33, 0.06, 0.55, 5.0, 40.0),
    ("Barhi", "Dried"): MechanicsPrior(500.0, 0.15, 0.37, 0.03, 64.4, 0.06, 0.4, 6.0, 50.0),
    ("Barhi", "Moistened"): MechanicsPrior(160.0, 0.15, 0.45, 0.03, 18.12, 0.06, 0.7, 4.0, 25.0),
    ("Barhi", "Normal"): MechanicsPrior(250.0, 0.15, 0.42, 0.03, 28.08, 0.06, 0.55, 5.0, 35.0),
    ("Sagai", "Dried"): MechanicsPrior(800.0, 0.15, 0.33, 0.03, 78.7, 0.06, 0.35, 7.0, 80.0),
    ("Sagai", "Moistened"): MechanicsPrior(260.0, 0.15, 0.42, 0.03, 20.64, 0.06, 0.6, 5.0, 40.0),
    ("Sagai", "Normal"): MechanicsPrior(400.0, 0.15, 0.38, 0.03, 29.16, 0.06, 0.5, 6.0, 50.0),
}
