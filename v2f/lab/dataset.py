"""The compression dataset in the paper's schema: generation by the virtual lab, loading and validation.

Units at this boundary are the paper's (cm, cm^2, cm^3, kPa, percent); everything inside is SI.
"""

from __future__ import annotations

import io
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from v2f.errors import InputError
from v2f.io import read_csv_rows
from v2f.lab.compression import CompressionTestConfig, Curve, run_compression_tests
from v2f.lab.detect import CurvePoints, detect_points
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES
from v2f.lab.sampling import FruitSample, draw_fruit, material_of, sample_rng
from v2f.physics.asae import asae_modulus_two_plate_pa
from v2f.physics.fruit import FruitBody
from v2f.physics.geometry import paper_volume, pinch_radii_m

LABEL_COLUMNS = ("sample_id", "date_type", "hydration_state")
NUMERIC_COLUMNS = ("Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3", "eps_y", "E_kPa", "nu", "stress_y_kPa")
SCHEMA = LABEL_COLUMNS + NUMERIC_COLUMNS
POSITIVE_COLUMNS = ("Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3", "eps_y", "E_kPa", "stress_y_kPa")
TRUTH_PREFIX = "truth_"
# Generous bounds on a date fruit (the largest cultivars are ~6 cm long), so that a typo or an overflow is caught
# here rather than as a non-finite loss in training; other numeric columns (truth_*) only need to stay finite in
# squares and products.
PLAUSIBLE_MAX = {
    "Y0_cm": 20.0,
    "Z0_cm": 30.0,
    "A0_cm2": 500.0,
    "V0_cm3": 10000.0,
    "eps_y": 100.0,
    "E_kPa": 1e6,
    "stress_y_kPa": 1e5,
}
PLAUSIBLE_MAX_OTHER = 1e9

_BATCH = 100  # fruits compressed in lockstep; bounds the memory of the force array


def _measure(
    fruit: FruitSample, points: CurvePoints, rng: np.random.Generator, config: CompressionTestConfig
) -> dict[str, float]:
    """What the lab records for one fruit: calipers, image area, the detected points and the moduli derived from them."""
    width = fruit.width_m + rng.normal(0.0, config.caliper_noise_mm / 1000.0)
    length = fruit.length_m + rng.normal(0.0, config.caliper_noise_mm / 1000.0)
    area = fruit.projected_area_m2 * (1.0 + rng.normal(0.0, config.area_noise_fraction))
    ll = points.linear_limit
    strain_ll = ll.deformation_m / width
    lateral = fruit.poisson_ratio * strain_ll * fruit.length_m + rng.normal(0.0, config.transverse_noise_mm / 1000.0)
    nu = float(np.clip(lateral / (strain_ll * length), 0.01, 0.499))
    r1, r1p = pinch_radii_m(width, length)
    modulus = float(asae_modulus_two_plate_pa(ll.force_n, ll.deformation_m, nu, float(r1), float(r1p)))
    return {
        "Y0_cm": width * 100.0,
        "Z0_cm": length * 100.0,
        "A0_cm2": area * 1e4,
        "V0_cm3": float(paper_volume(area, width)) * 1e6,
        "eps_y": 100.0 * points.bioyield.deformation_m / width,
        "E_kPa": modulus / 1e3,
        "nu": nu,
        "stress_y_kPa": points.bioyield.force_n / area / 1e3,
    }


def _truth(fruit: FruitSample, body: FruitBody, i: int, bioyield: np.ndarray) -> dict[str, float]:
    area = fruit.projected_area_m2
    return {
        "truth_Y0_cm": fruit.width_m * 100.0,
        "truth_Z0_cm": fruit.length_m * 100.0,
        "truth_A0_cm2": area * 1e4,
        "truth_mass_g": fruit.mass_kg * 1e3,
        "truth_E_kPa": fruit.relaxed_modulus_pa / 1e3,
        "truth_nu": fruit.poisson_ratio,
        "truth_maxwell_ratio": fruit.maxwell_modulus_ratio,
        "truth_relaxation_time_s": fruit.relaxation_time_s,
        "truth_bioyield_pressure_kPa": fruit.bioyield_pressure_pa / 1e3,
        "truth_skin_N_per_m": fruit.skin_stiffness_n_per_m,
        "truth_flesh_thickness_mm": fruit.flesh_thickness_m * 1e3,
        "truth_eps_y": 100.0 * bioyield[0] / fruit.width_m,
        "truth_D_y_mm": bioyield[0] * 1e3,
        "truth_F_y_N": bioyield[1],
        "truth_stress_y_kPa": bioyield[1] / area / 1e3,
        "truth_D_R_mm": body.rupture_deformation_m[i] * 1e3,
    }


def simulate_samples(
    seed: int, indices: list[int], config: CompressionTestConfig, progress: bool = False
) -> tuple[list[FruitSample], list[Curve], list[dict[str, float]]]:
    """Draw and test the fruits `indices` of the dataset of `seed`; returns fruits, raw curves and table rows."""
    fruits, curves, rows = [], [], []
    bar = tqdm(total=len(indices), desc="compression tests", unit="fruit", disable=not progress)
    for start in range(0, len(indices), _BATCH):
        chunk = indices[start : start + _BATCH]
        rngs = [sample_rng(seed, i) for i in chunk]
        batch = [draw_fruit(rng) for rng in rngs]
        body = FruitBody([f.width_m for f in batch], [f.length_m for f in batch], material_of(batch))
        batch_curves, bioyield = run_compression_tests(body, config, rngs)
        for k, (i, fruit, curve, rng) in enumerate(zip(chunk, batch, batch_curves, rngs, strict=True)):
            points = detect_points(curve, source=f"sample {i}")
            row = {"sample_id": f"S{i:05d}", "date_type": fruit.cultivar, "hydration_state": fruit.hydration}
            row |= _measure(fruit, points, rng, config)
            row |= _truth(fruit, body, k, bioyield[k])
            fruits.append(fruit)
            curves.append(curve)
            rows.append(row)
        bar.update(len(chunk))
    bar.close()
    return fruits, curves, rows


def make_dataset(
    n: int, seed: int, config: CompressionTestConfig | None = None, progress: bool = False
) -> pd.DataFrame:
    """Generate `n` samples; sample i depends only on (seed, i), so a larger dataset extends a smaller one."""
    if n <= 0:
        raise InputError(f"--n: must be a positive number of samples, got {n}")
    _, _, rows = simulate_samples(seed, list(range(n)), config or CompressionTestConfig(), progress=progress)
    return pd.DataFrame(rows)


def dataset_metadata(n: int, seed: int, config: CompressionTestConfig) -> dict:
    from v2f import __version__

    return {
        "generator": "v2f virtual compression lab",
        "version": __version__,
        "n": n,
        "seed": seed,
        "test": asdict(config),
    }


def to_csv_text(frame: pd.DataFrame) -> str:
    buffer = io.StringIO()
    frame.to_csv(buffer, index=False, float_format="%.6g")
    return buffer.getvalue()


# --- loading and validation ----------------------------------------------------------------------------------------


def load_dataset(path: Path) -> pd.DataFrame:
    """Read and validate a dataset CSV (the lab's or a real lab's in the same schema).

    Raises InputError naming the file, the line and the column of the first problem found.
    """
    path = Path(path)
    rows = read_csv_rows(path, "dataset CSV")
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise InputError(f"{path}: empty file (expected a header with {', '.join(SCHEMA)})")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in SCHEMA if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    duplicated = sorted({h for h in header if header.count(h) > 1})
    if duplicated:
        raise InputError(f"{path}: duplicated column(s) {', '.join(duplicated)}")
    body = [r for r in rows[1:] if any(cell.strip() for cell in r)]
    if not body:
        raise InputError(f"{path}: no data rows")
    index = {c: header.index(c) for c in header}
    numeric = [c for c in header if c in NUMERIC_COLUMNS or c.startswith(TRUTH_PREFIX)]
    records: dict[str, list] = {c: [] for c in header}
    seen_ids: dict[str, int] = {}
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise InputError(f"{path}: line {line}: {len(row)} cells, the header has {len(header)}")
        cells = {c: row[index[c]].strip() for c in header}
        _check_labels(path, line, cells, seen_ids)
        for c in header:
            records[c].append(_number(path, line, c, cells[c]) if c in numeric else cells[c])
    return pd.DataFrame(records)


def _check_labels(path: Path, line: int, cells: dict[str, str], seen_ids: dict[str, int]) -> None:
    sample_id = cells["sample_id"]
    if not sample_id:
        raise InputError(f"{path}: line {line}, column sample_id: empty")
    if sample_id in seen_ids:
        raise InputError(f"{path}: line {line}, column sample_id: {sample_id!r} repeats line {seen_ids[sample_id]}")
    seen_ids[sample_id] = line
    for column, levels in (("date_type", CULTIVARS), ("hydration_state", HYDRATION_STATES)):
        if cells[column] not in levels:
            raise InputError(
                f"{path}: line {line}, column {column}: unknown label {cells[column]!r} (expected one of {', '.join(levels)})"
            )


def _number(path: Path, line: int, column: str, cell: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise InputError(f"{path}: line {line}, column {column}: not a number ({cell!r})") from None
    if not np.isfinite(value):
        raise InputError(f"{path}: line {line}, column {column}: not a finite number ({cell!r})")
    if column in POSITIVE_COLUMNS and value <= 0.0:
        raise InputError(f"{path}: line {line}, column {column}: must be positive, got {cell}")
    if column == "nu" and not 0.0 < value < 0.5:
        raise InputError(f"{path}: line {line}, column nu: Poisson ratio must lie in (0, 0.5), got {cell}")
    limit = PLAUSIBLE_MAX.get(column, PLAUSIBLE_MAX_OTHER)
    if abs(value) > limit:
        raise InputError(f"{path}: line {line}, column {column}: {cell} is not a plausible value (at most {limit:g})")
    return value


def describe(frame: pd.DataFrame) -> pd.DataFrame:
    """Counts and means per (date_type, hydration_state) group, plus the yield force F = sigma_y A0 in N."""
    data = frame.assign(F_y_N=frame["stress_y_kPa"] * frame["A0_cm2"] * 0.1)
    grouped = data.groupby(["date_type", "hydration_state"])
    means = grouped[[*NUMERIC_COLUMNS, "F_y_N"]].mean()
    means.insert(0, "n", grouped.size())
    return means
