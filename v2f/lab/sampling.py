"""Draw individual fruits from the priors: geometry, mass and mechanics, each from its own seeded generator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from v2f.lab.priors import CULTIVARS, DENSITY_SCALE, HYDRATION_STATES, MECHANICS, SHAPES, SIZE_SCALE
from v2f.physics.fruit import FruitMaterial


@dataclass(frozen=True)
class FruitSample:
    """The hidden truth of one fruit (SI)."""

    cultivar: str
    hydration: str
    width_m: float  # Y0
    length_m: float  # Z0
    area_factor: float
    mass_kg: float
    relaxed_modulus_pa: float
    poisson_ratio: float
    maxwell_modulus_ratio: float
    relaxation_time_s: float
    bioyield_pressure_pa: float
    skin_stiffness_n_per_m: float
    flesh_thickness_m: float

    @property
    def projected_area_m2(self) -> float:
        return float(np.pi / 4.0 * self.width_m * self.length_m * self.area_factor)


def sample_rng(seed: int, index: int) -> np.random.Generator:
    """Generator of sample `index` under `seed`: the same fruit whatever the size of the batch it is drawn in."""
    return np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(index,)))


def _lognormal(rng: np.random.Generator, mean: float, cv: float) -> float:
    sigma = np.sqrt(np.log1p(cv**2))
    return float(mean * np.exp(rng.normal(-0.5 * sigma**2, sigma)))


def draw_fruit(rng: np.random.Generator, cultivar: str | None = None, hydration: str | None = None) -> FruitSample:
    """One fruit; cultivar and hydration are drawn uniformly unless given."""
    cultivar = cultivar or str(rng.choice(CULTIVARS))
    hydration = hydration or str(rng.choice(HYDRATION_STATES))
    shape = SHAPES[cultivar]
    mech = MECHANICS[(cultivar, hydration)]
    scale = SIZE_SCALE[hydration]
    # Width and aspect ratio: correlated log-normal width and length reproduce the published corr(L, W).
    sw, sl = np.sqrt(np.log1p(shape.width_cv**2)), np.sqrt(np.log1p(shape.length_cv**2))
    cov = [[sw**2, shape.length_width_corr * sw * sl], [shape.length_width_corr * sw * sl, sl**2]]
    zw, zl = rng.multivariate_normal([0.0, 0.0], cov)
    width_cm = shape.width_cm * scale * np.exp(zw - 0.5 * sw**2)
    length_cm = shape.width_cm * shape.aspect_ratio * scale * np.exp(zl - 0.5 * sl**2)
    area_factor = float(np.clip(rng.normal(shape.area_factor, 0.01), 0.9, 1.0))
    volume_cm3 = np.pi / 6.0 * width_cm**2 * length_cm * area_factor
    density = shape.density_g_cm3 * DENSITY_SCALE[hydration] * (1.0 + rng.normal(0.0, 0.02))
    pit_fraction = float(np.clip(rng.normal(shape.pit_width_fraction, 0.03), 0.2, 0.5))
    return FruitSample(
        cultivar=cultivar,
        hydration=hydration,
        width_m=float(width_cm) / 100.0,
        length_m=float(length_cm) / 100.0,
        area_factor=area_factor,
        mass_kg=float(volume_cm3 * density) / 1000.0,
        relaxed_modulus_pa=_lognormal(rng, mech.modulus_kpa, mech.modulus_cv) * 1e3,
        poisson_ratio=float(np.clip(rng.normal(mech.poisson, mech.poisson_sd), 0.25, 0.49)),
        maxwell_modulus_ratio=_lognormal(rng, mech.maxwell_ratio, 0.15),
        relaxation_time_s=_lognormal(rng, mech.relaxation_time_s, 0.2),
        bioyield_pressure_pa=_lognormal(rng, mech.bioyield_pressure_kpa, mech.bioyield_pressure_cv) * 1e3,
        skin_stiffness_n_per_m=_lognormal(rng, mech.skin_stiffness_n_per_m, 0.25),
        flesh_thickness_m=float(width_cm) / 100.0 * (1.0 - pit_fraction) / 2.0,
    )


def material_of(samples: list[FruitSample]) -> FruitMaterial:
    """Batch the mechanics of several fruits into one array-valued material."""

    def col(name: str) -> np.ndarray:
        return np.array([getattr(s, name) for s in samples], float)

    return FruitMaterial(
        relaxed_modulus_pa=col("relaxed_modulus_pa"),
        poisson_ratio=col("poisson_ratio"),
        maxwell_modulus_ratio=col("maxwell_modulus_ratio"),
        relaxation_time_s=col("relaxation_time_s"),
        bioyield_pressure_pa=col("bioyield_pressure_pa"),
        skin_stiffness_n_per_m=col("skin_stiffness_n_per_m"),
        flesh_thickness_m=col("flesh_thickness_m"),
    )
