"""Benchmarks (not timed tests): dataset generation, the whole `v2f cv`, the twin's step rate and render times.

Run: python benchmarks/run.py [--n 500] [--only lab|twin] [--out benchmarks/results.json]
Targets from the issues: 500 samples in under 30 s; the full cv (13 models x 5 folds) in under 60 s, on 2 cores.
The twin's figures are reported: raw mj_step of the full scene on one core, and RGB, depth and segmentation
render times at the ZED's VGA resolution (672x376).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import v2f.sim  # noqa: F401  (GL backend before mujoco)
from v2f.io import atomic_write_json


def _row(name: str, value: float, target: float | None = None) -> None:
    if target is None:
        print(f"{name:44s} {value:10.3f}")
    else:
        print(f"{name:44s} {value:10.3f} {target:8.2f} {value / target:7.2f}")


def bench_lab(n: int, seed: int) -> dict:
    from v2f.lab.dataset import make_dataset
    from v2f.model.evaluate import evaluate

    start = time.perf_counter()
    frame = make_dataset(n, seed)
    generation = time.perf_counter() - start
    start = time.perf_counter()
    evaluation = evaluate(frame, seed=seed)
    cv = time.perf_counter() - start
    _row(f"dataset: {n} samples (s)", generation, 30.0)
    _row("dataset: samples per second", n / generation)
    _row("cv: 13 models x 5 folds + holdout (s)", cv, 60.0)
    for name, seconds in sorted(evaluation.seconds.items(), key=lambda kv: -kv[1]):
        _row(f"  cv: {name} (s)", seconds)
    return {"n": n, "seed": seed, "dataset_seconds": generation, "samples_per_second": n / generation,
            "cv_seconds": cv, "cv_seconds_per_model": evaluation.seconds}  # fmt: skip


def bench_twin(seed: int) -> dict:
    import mujoco

    from v2f.sim.config import SceneConfig
    from v2f.sim.render import StereoRenderer
    from v2f.sim.snapshot import make_twin

    results = {}
    for shadows in (True, False):
        config = SceneConfig(shadows=shadows)
        start = time.perf_counter()
        twin = make_twin(config, "Ajwa", "Normal", seed)
        build = time.perf_counter() - start
        m, d = twin.model, twin.data
        steps = 20000
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        rate = steps / (time.perf_counter() - start)
        times = {}
        with StereoRenderer(twin) as renderer:
            for kind, call in (("rgb", renderer.rgb), ("depth", renderer.depth), ("segmentation", renderer.mask)):
                call()
                start = time.perf_counter()
                for _ in range(10):
                    call()
                times[kind] = (time.perf_counter() - start) / 10
        tag = "shadows" if shadows else "no shadows"
        if shadows:
            _row("twin: scene build + calibration + settle (s)", build)
            _row("twin: raw mj_step, full scene (steps/s)", rate)
            _row("twin: simulated seconds per wall second", rate * m.opt.timestep)
        for kind, seconds in times.items():
            _row(f"twin: {kind} 672x376, {tag} (ms)", seconds * 1e3)
        results[tag] = {"build_seconds": build, "steps_per_second": rate, "timestep_s": m.opt.timestep,
                        "render_ms": {k: v * 1e3 for k, v in times.items()}}  # fmt: skip
    return results


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", choices=("lab", "twin"))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results.json"))
    args = parser.parse_args()

    print(f"{'figure':44s} {'value':>10s} {'target':>8s} {'ratio':>7s}")
    results = {}
    if args.only in (None, "lab"):
        results["lab"] = bench_lab(args.n, args.seed)
    if args.only in (None, "twin"):
        results["twin"] = bench_twin(args.seed)
    atomic_write_json(args.out, results)


if __name__ == "__main__":
    main()
