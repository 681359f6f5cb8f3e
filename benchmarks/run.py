"""Benchmarks (not timed tests): dataset generation rate and the whole `v2f cv`, split per model.

Run: python benchmarks/run.py [--n 500] [--out benchmarks/results.json]
Targets from the issues: 500 samples in under 30 s; the full cv (13 models x 5 folds) in under 60 s, on 2 cores.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from v2f.io import atomic_write_json
from v2f.lab.dataset import make_dataset
from v2f.model.evaluate import evaluate


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results.json"))
    args = parser.parse_args()

    start = time.perf_counter()
    frame = make_dataset(args.n, args.seed)
    generation = time.perf_counter() - start
    start = time.perf_counter()
    evaluation = evaluate(frame, seed=args.seed)
    cv = time.perf_counter() - start

    print(f"{'figure':40s} {'value':>10s} {'target':>8s} {'ratio':>7s}")
    print(f"{'dataset: ' + str(args.n) + ' samples (s)':40s} {generation:10.2f} {30.0:8.1f} {generation / 30.0:7.2f}")
    print(f"{'dataset: samples per second':40s} {args.n / generation:10.1f}")
    print(f"{'cv: 13 models x 5 folds + holdout (s)':40s} {cv:10.2f} {60.0:8.1f} {cv / 60.0:7.2f}")
    for name, seconds in sorted(evaluation.seconds.items(), key=lambda kv: -kv[1]):
        print(f"{'  cv: ' + name + ' (s)':40s} {seconds:10.2f}")
    atomic_write_json(args.out, {"n": args.n, "seed": args.seed, "dataset_seconds": generation,
                                 "samples_per_second": args.n / generation, "cv_seconds": cv,
                                 "cv_seconds_per_model": evaluation.seconds})  # fmt: skip


if __name__ == "__main__":
    main()
