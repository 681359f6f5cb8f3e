"""A plate-compression test of fruits at constant speed, read through a noisy, finite-rate load cell."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from v2f.errors import InputError
from v2f.physics.fruit import FruitBody
from v2f.physics.hertz import FloatArray


@dataclass(frozen=True)
class CompressionTestConfig:
    """The test machine: ASAE S368-style two-plate compression."""

    speed_mm_per_min: float = 20.0
    sample_rate_hz: float = 500.0
    load_cell_noise_n: float = 0.004  # 1-sigma electrical noise
    load_cell_resolution_n: float = 0.001
    stop_after_rupture: float = 1.25  # end of stroke as a multiple of the rupture deformation
    caliper_noise_mm: float = 0.02
    area_noise_fraction: float = 0.01  # projected area from a calibrated top-view image
    transverse_noise_mm: float = 0.01  # lateral expansion, for the Poisson ratio

    def __post_init__(self) -> None:
        """Refuse a machine that cannot run a test, or one whose record would not fit in memory."""
        for name, (low, high) in LIMITS.items():
            value = getattr(self, name)
            if not low <= value <= high:
                raise InputError(f"[lab] {name}: must lie in [{low:g}, {high:g}], got {value!r}")
        per_mm = self.sample_rate_hz * 60.0 / self.speed_mm_per_min
        if per_mm > MAX_SAMPLES_PER_MM:
            raise InputError(
                f"[lab] sample_rate_hz / speed_mm_per_min: {per_mm:.3g} samples per mm of stroke, at "
                f"most {MAX_SAMPLES_PER_MM:.0e} (a batch of records must fit in memory)"
            )


# Plausible ranges of a universal testing machine.
LIMITS = {
    "speed_mm_per_min": (0.1, 1000.0),
    "sample_rate_hz": (1.0, 20000.0),
    "load_cell_noise_n": (0.0, 1.0),
    "load_cell_resolution_n": (1e-6, 0.1),
    "stop_after_rupture": (1.05, 3.0),
    "caliper_noise_mm": (0.0, 1.0),
    "area_noise_fraction": (0.0, 0.5),
    "transverse_noise_mm": (0.0, 1.0),
}
MAX_SAMPLES_PER_MM = 1e5  # ~10 mm of stroke x 100 fruits in lockstep: 800 MB of forces


@dataclass(frozen=True)
class Curve:
    """One force-deformation record (SI)."""

    time_s: FloatArray
    deformation_m: FloatArray
    force_n: FloatArray


def run_compression_tests(
    body: FruitBody, config: CompressionTestConfig, noise: list[np.random.Generator]
) -> tuple[list[Curve], FloatArray]:
    """Compress every fruit of `body` at constant speed to past its rupture point.

    All fruits advance in lockstep on one time grid (a vectorised batch) and each record is cut at its own end of
    stroke. `noise[i]` draws fruit i's load-cell noise, so a fruit's curve does not depend on the batch it ran in.
    Returns the noisy curves and, per fruit, the true bioyield (deformation m, force N): the first local maximum of
    the noise-free record, which is the ASAE definition applied to the hidden truth.
    """
    speed = config.speed_mm_per_min / 1000.0 / 60.0
    dt = 1.0 / config.sample_rate_hz
    end = config.stop_after_rupture * body.rupture_deformation_m
    n_steps = int(np.ceil(end.max() / speed / dt)) + 1
    time = np.arange(n_steps) * dt
    body.reset()
    forces = np.empty((n_steps, body.n))
    for k, t in enumerate(time):
        forces[k] = body.step(speed * t, dt)
    deformation = speed * time
    first_drop = np.argmax(np.diff(forces, axis=0) < 0.0, axis=0)
    columns = np.arange(body.n)
    true_bioyield = np.stack([deformation[first_drop], forces[first_drop, columns]], axis=1)
    curves = []
    for i in range(body.n):
        last = int(np.searchsorted(deformation, end[i])) + 1
        clean = forces[:last, i]
        measured = clean + noise[i].normal(0.0, config.load_cell_noise_n, size=last)
        measured = np.round(measured / config.load_cell_resolution_n) * config.load_cell_resolution_n
        curves.append(Curve(time[:last].copy(), deformation[:last].copy(), measured))
    return curves, true_bioyield
