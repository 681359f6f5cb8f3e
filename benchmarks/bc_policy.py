"""The behaviour-cloning policy against the scripted V2F, on fruits it never saw, trained under two CPU kernels.

For each demonstration count N: the first N rollouts of `experiments/bc_demos.toml` (V2F's recorded grasps; a
refused fruit records nothing), exported as a LeRobot dataset, then `v2f train-bc` once under each kernel setting.
Every policy and the scripted `v2f` then meet the same fruits: a campaign at a seed the demonstrations never used,
over every cultivar and hydration. Prints placed, lost, damaged, slipped and success (with its Wilson interval) per
policy, and whether the two kernels' policies gave the same results row for row.

Run: python benchmarks/bc_policy.py [--demos 4,36] [--fruits-per-cell 4] [--seed 5000] [--workers 2]
     [--kernels default,ATEN_CPU_CAPABILITY=default] [--out benchmarks/bc_policy.json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
V2F = [sys.executable, "-m", "v2f.cli"]


def _run(command: list[str], env: dict[str, str] | None = None) -> None:
    subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL, cwd=ROOT)


def _environment(setting: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "ATEN_CPU_CAPABILITY")}
    if setting != "default":
        key, _, value = setting.partition("=")
        env[key] = value
    return env


def _behaviour(row: dict) -> dict:
    """A results row less what names the policy or times the run: what the fruit went through."""
    return {k: v for k, v in row.items() if k not in ("policy", "rollout_id", "wall_s")}


def _summary(rows: list[dict]) -> dict:
    from v2f.campaign.stats import wilson_interval

    n = len(rows)
    success = sum(bool(r["success"]) for r in rows)
    low, high = wilson_interval(success, n)
    count = {o: sum(r["outcome"] == o for r in rows) for o in ("placed", "lost", "refused", "aborted", "released")}
    return {
        "fruits": n,
        **count,
        "damage": sum(bool(r.get("damage")) for r in rows),
        "slip": sum(bool(r.get("slip")) for r in rows),
        "success": success / max(n, 1),
        "success_wilson95": [low, high],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", default="4,36", help="demonstration rollouts, comma-separated")
    parser.add_argument("--fruits-per-cell", type=int, default=4, help="held-out fruits per (cultivar, hydration)")
    parser.add_argument("--seed", type=int, default=5000, help="the held-out campaign's seed")
    parser.add_argument("--epochs", type=int, default=600)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--kernels", default="default,ATEN_CPU_CAPABILITY=default")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "bc_policy.json")
    args = parser.parse_args()
    demos = sorted({int(n) for n in args.demos.split(",")})
    kernels = args.kernels.split(",")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        recorded = work / "demos"
        policies: dict[str, str] = {}
        done = 0
        for n in demos:
            campaign = ["campaign", "--config", "experiments/bc_demos.toml", "--workers", str(args.workers)]
            _run([*V2F, *campaign, "--limit", str(n - done), "--out", str(recorded)])
            done = n
            data = work / f"data-{n}"
            _run([*V2F, "export", "lerobot", str(recorded), "--out", str(data)])
            for setting in kernels:
                policy = work / f"policy-{n}-{len(policies)}"
                train = [*V2F, "train-bc", str(data), "--epochs", str(args.epochs), "--out", str(policy), "--quiet"]
                _run(train, _environment(setting))
                policies[f"learned ({n} rollouts, trained under {setting})"] = f"learned:{policy}"
        held_out = work / "held-out"
        held_out.mkdir()
        shutil.copytree(recorded / "model", held_out / "model")
        names = ["v2f", *policies.values()]
        toml = work / "held_out.toml"
        toml.write_text(
            f'[campaign]\nname = "bc-held-out"\nseed = {args.seed}\nfruits_per_cell = {args.fruits_per_cell}\n'
            f"policies = {json.dumps(names)}\n"
        )
        _run([*V2F, "campaign", "--config", str(toml), "--workers", str(args.workers), "--out", str(held_out)])
        rows = [json.loads(line) for line in (held_out / "results.jsonl").read_text().splitlines() if line.strip()]
    by_policy = {name: [r for r in rows if r["policy"] == name] for name in names}
    labels = {"v2f": "v2f (scripted)"} | {v: k for k, v in policies.items()}
    results = {labels[name]: _summary(group) for name, group in by_policy.items()}
    same_across_kernels = {}
    for n in demos:
        group = [name for label, name in policies.items() if label.startswith(f"learned ({n} ")]
        outcomes = [sorted(json.dumps(_behaviour(r), sort_keys=True) for r in by_policy[name]) for name in group]
        same_across_kernels[n] = all(o == outcomes[0] for o in outcomes)
    header = f"{'policy':52s} {'fruits':>6s} {'placed':>6s} {'lost':>5s} {'damage':>6s} {'slip':>5s}  success [95 %]"
    print(header)
    for label, s in results.items():
        low, high = s["success_wilson95"]
        print(
            f"{label:52s} {s['fruits']:6d} {s['placed']:6d} {s['lost']:5d} {s['damage']:6d} {s['slip']:5d}  "
            f"{s['success']:.3f} [{low:.2f}, {high:.2f}]"
        )
    for n, same in same_across_kernels.items():
        print(
            f"{n} rollouts: the kernels' policies gave {'identical' if same else 'different'} results, fruit by fruit"
        )
    wall = time.perf_counter() - start
    print(f"wall time {wall:.0f} s")
    from v2f.io import atomic_write_json

    atomic_write_json(
        args.out,
        {
            "demos": demos,
            "kernels": kernels,
            "seed": args.seed,
            "results": results,
            "same_outcomes_across_kernels": same_across_kernels,
            "wall_s": wall,
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
