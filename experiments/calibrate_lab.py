"""Calibrate the lab's bioyield pressures to target yield stresses (kPa) per group, for the mean fruit.

Prints the bioyield pressure that puts each group's mean fruit at its target; `v2f/lab/priors.py` holds the result.
Targets: Normal hydration at the paper's Table III forces over its areas (Ajwa 1.25 N / 7.47 cm^2 and so on); Dried
and Moistened chosen so that the spread of stress_y is near Table I's mean-predictor RMSE (about 1.5 kPa).
Run: python experiments/calibrate_lab.py
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import brentq

from v2f.lab.compression import CompressionTestConfig, run_compression_tests
from v2f.lab.priors import MECHANICS, SHAPES, SIZE_SCALE
from v2f.lab.sampling import FruitSample, material_of
from v2f.physics.fruit import FruitBody

TARGET_STRESS_KPA = {
    ("Ajwa", "Dried"): 3.6,
    ("Ajwa", "Moistened"): 1.1,
    ("Ajwa", "Normal"): 1.67,
    ("Barhi", "Dried"): 2.8,
    ("Barhi", "Moistened"): 0.55,
    ("Barhi", "Normal"): 0.84,
    ("Sagai", "Dried"): 2.3,
    ("Sagai", "Moistened"): 0.35,
    ("Sagai", "Normal"): 0.42,
}


def mean_fruit(cultivar: str, hydration: str, bioyield_pressure_pa: float) -> FruitSample:
    shape, mech = SHAPES[cultivar], MECHANICS[(cultivar, hydration)]
    width = shape.width_cm * SIZE_SCALE[hydration] / 100.0
    return FruitSample(
        cultivar,
        hydration,
        width,
        width * shape.aspect_ratio,
        shape.area_factor,
        0.0,
        mech.modulus_kpa * 1e3,
        mech.poisson,
        mech.maxwell_ratio,
        mech.relaxation_time_s,
        bioyield_pressure_pa,
        mech.skin_stiffness_n_per_m,
        width * (1 - shape.pit_width_fraction) / 2,
    )


def yield_stress_kpa(fruit: FruitSample, config: CompressionTestConfig) -> float:
    body = FruitBody(fruit.width_m, fruit.length_m, material_of([fruit]))
    quiet = dataclasses.replace(config, load_cell_noise_n=0.0)
    _, bioyield = run_compression_tests(body, quiet, [np.random.default_rng(0)])
    return float(bioyield[0, 1]) / fruit.projected_area_m2 / 1e3


def main() -> None:
    config = CompressionTestConfig()
    for (cultivar, hydration), target in TARGET_STRESS_KPA.items():

        def residual(p: float, cultivar: str = cultivar, hydration: str = hydration, target: float = target) -> float:
            return yield_stress_kpa(mean_fruit(cultivar, hydration, p), config) - target

        p = brentq(residual, 1e4, 4e5, rtol=1e-4)
        fruit = mean_fruit(cultivar, hydration, p)
        print(
            f"{cultivar:6s} {hydration:10s} target {target:5.2f} kPa  bioyield pressure {p / 1e3:8.2f} kPa  "
            f"F_y {target * fruit.projected_area_m2 * 1e3:5.3f} N"
        )


if __name__ == "__main__":
    main()
