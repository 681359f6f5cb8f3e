"""The twin is the same on every CPU. Under every OpenBLAS kernel this CPU can execute (read from its flags), under
the default kernel, with numpy's SIMD dispatch switched off (`NPY_DISABLE_CPU_FEATURES`) and with torch at its
baseline kernels (`ATEN_CPU_CAPABILITY=default`), each in a fresh process: the scenes' compiled models, six episodes
(a fixed force, the default policy with a trained model, and a learned policy, each at two seeds) and a four-rollout
campaign hash the same: states.npz and results.jsonl, bit for bit.

On the code before the closed-form IK, the fixed-force Ajwa episode at seed 0 differed between Prescott and this
CPU's SapphireRapids kernel: a linear move's damped least-squares IK stopped at another iterate (1e-8 rad), and one
joint command rounded to the neighbouring 2^-20 rad step (`benchmarks/divergence.py` finds it)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from bc_fixtures import train_bc_policy

pytestmark = pytest.mark.slow

# OpenBLAS's x86-64 kernels, oldest first, with the CPU flags each needs (/proc/cpuinfo's names).
KERNEL_FLAGS: dict[str, set[str]] = {
    "Prescott": {"sse2", "pni"},
    "Nehalem": {"ssse3", "sse4_1", "sse4_2"},
    "Sandybridge": {"avx"},
    "Haswell": {"avx2", "fma"},
    "Zen": {"avx2", "fma"},
    "SkylakeX": {"avx512f", "avx512bw", "avx512dq", "avx512vl", "avx512cd"},
    "CooperLake": {"avx512f", "avx512bw", "avx512vl", "avx512_bf16"},
    "SapphireRapids": {"avx512f", "avx512bw", "avx512vl", "avx512_bf16", "avx512_fp16", "amx_tile"},
}

# Runs in each variant's fresh interpreter: the scenes' hashes, the episodes and the campaign, then what ran.
CHILD = """
import hashlib, json, shutil, sys
from pathlib import Path
import numpy as np
from threadpoolctl import threadpool_info
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
import torch
from v2f.cli import main
from v2f.sim.config import SceneConfig
from v2f.sim.snapshot import make_twin

out, commands, model = Path(sys.argv[1]), json.loads(sys.argv[2]), Path(sys.argv[3])
models = {}
for cultivar, hydration, seed in (("Ajwa", "Normal", 0), ("Sagai", "Dried", 5), ("Barhi", "Moistened", 11)):
    twin = make_twin(SceneConfig(), cultivar, hydration, seed)
    digest = hashlib.sha256()
    for name in sorted(n for n in dir(twin.model) if not n.startswith("_")):
        value = getattr(twin.model, name)
        if isinstance(value, np.ndarray):
            digest.update(name.encode() + np.ascontiguousarray(value).tobytes())
    digest.update(np.ascontiguousarray(twin.data.qpos).tobytes())  # after the settle on the stand
    models[f"{cultivar}-{hydration}-{seed}"] = digest.hexdigest()
codes = {}
for name, args in commands.items():
    if args[0] == "campaign":  # a campaign's run directory holds its model
        shutil.copytree(model, out / name / "model")
    try:
        codes[name] = main([*args, "--out", str(out / name)])
    except SystemExit as exit_:
        codes[name] = exit_.code
blas = {Path(i["filepath"]).parent.name: i.get("architecture") for i in threadpool_info()
        if i.get("internal_api") == "openblas"}
simd = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
print(json.dumps({"models": models, "codes": codes, "openblas": blas, "simd": simd,
                  "torch": torch.backends.cpu.get_cpu_capability()}))
"""


def cpu_flags() -> set[str]:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def runnable_kernels(flags: set[str]) -> list[str]:
    return [kernel for kernel, needs in KERNEL_FLAGS.items() if needs <= flags]


def _dispatched_simd() -> str:
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f))


def variants() -> dict[str, dict[str, str]]:
    keys = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "ATEN_CPU_CAPABILITY")
    base = {k: v for k, v in os.environ.items() if k not in keys}
    found = {"default": base}
    found |= {kernel.lower(): base | {"OPENBLAS_CORETYPE": kernel} for kernel in runnable_kernels(cpu_flags())}
    found["no-simd"] = base | {"NPY_DISABLE_CPU_FEATURES": _dispatched_simd()}
    found["torch-default"] = base | {"ATEN_CPU_CAPABILITY": "default"}
    return found


def _digest(path: Path) -> str:
    digest = hashlib.sha256()
    if path.suffix == ".npz":
        with np.load(path) as arrays:
            for name in sorted(arrays.files):
                digest.update(name.encode() + np.ascontiguousarray(arrays[name]).tobytes())
    else:  # results.jsonl: its rows less the wall time, in rollout order
        rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        for row in sorted(rows, key=lambda r: r["rollout_id"]):
            row.pop("wall_s", None)
            digest.update(json.dumps(row, sort_keys=True).encode())
    return digest.hexdigest()


@pytest.fixture(scope="module")
def bc_policy(small_model, tmp_path_factory):
    return train_bc_policy(small_model, tmp_path_factory.mktemp("bc-cross"), (11, 12, 13))


def _commands(model_dir: Path, policy_dir: Path, campaign_toml: Path) -> dict[str, list[str]]:
    episode = ["run", "--backend", "sim", "--model", str(model_dir), "--no-record"]
    commands = {}
    for seed in (0, 3):
        commands[f"fixed-{seed}"] = [*episode, "--policy", "fixed:0.3", "--cultivar", "Ajwa", "--seed", str(seed)]
        commands[f"default-{seed}"] = [*episode, "--cultivar", "Barhi", "--hydration", "Dried", "--seed", str(seed)]
    for seed in (7, 14):
        commands[f"learned-{seed}"] = [*episode, "--policy", f"learned:{policy_dir}", "--cultivar", "Ajwa"]
        commands[f"learned-{seed}"] += ["--seed", str(seed)]
    commands["campaign"] = ["campaign", "--config", str(campaign_toml), "--workers", "1"]
    return commands


def test_scenes_episodes_and_a_campaign_are_identical_under_every_kernel(small_model_dir, bc_policy, tmp_path):
    campaign = tmp_path / "campaign.toml"
    campaign.write_text(
        '[campaign]\nname = "cross"\nseed = 3\ncultivars = ["Ajwa", "Sagai"]\nhydrations = ["Dried"]\n'
        'fruits_per_cell = 1\nsafety_factors = [0.6]\npolicies = ["v2f:p20+fast", "fixed:0.3"]\n'
    )
    commands = _commands(small_model_dir, bc_policy, campaign)
    running, prints = {}, {}
    for name, env in variants().items():
        out = tmp_path / name
        child = [sys.executable, "-c", CHILD, str(out), json.dumps(commands), str(small_model_dir)]
        running[name] = subprocess.Popen(child, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if len(running) >= 2 or name == list(variants())[-1]:
            for done, process in running.items():
                stdout, stderr = process.communicate(timeout=1200)
                assert process.returncode == 0, stderr[-3000:]
                prints[done] = json.loads(stdout.strip().splitlines()[-1])
            running = {}
    # The variants really ran different code: other BLAS kernels, numpy without SIMD, torch at its baseline. Each
    # OpenBLAS build maps a kernel name to what it has (numpy's takes Katmai for Prescott, Haswell for Zen and
    # SkylakeX for CooperLake here), so the check is that the named kernels reached numpy's in several forms.
    kernels = runnable_kernels(cpu_flags())
    numpy_kernels = {prints[k.lower()]["openblas"].get("numpy.libs") for k in kernels}
    assert len(numpy_kernels) >= min(3, len(kernels)), {k: prints[k.lower()]["openblas"] for k in kernels}
    if prints["default"]["simd"]:
        assert prints["no-simd"]["simd"] == []
    assert prints["torch-default"]["torch"] == "DEFAULT"
    reference = prints["default"]
    assert set(reference["codes"].values()) <= {0, 1, 3}, reference["codes"]
    digests = {}
    for name in prints:
        assert prints[name]["models"] == reference["models"], name
        assert prints[name]["codes"] == reference["codes"], name
        files = [tmp_path / name / f"{e}" / "states.npz" for e in commands if e != "campaign"]
        files.append(tmp_path / name / "campaign" / "results.jsonl")
        digests[name] = {f.parent.name: _digest(f) for f in files if f.is_file()}
    assert len(digests["default"]) >= 6, digests["default"]
    differing = {name: d for name, d in digests.items() if d != digests["default"]}
    assert not differing, json.dumps(digests, indent=1)


def test_training_gives_the_same_artifacts_under_every_kernel(bc_policy, tmp_path):
    """`v2f train` (Stage 3 off, as this lab's data chooses) and `v2f train-bc` write the same files, bit for bit,
    under the default kernel, Prescott, numpy without SIMD and torch at another capability."""
    dataset = tmp_path / "lab.csv"
    assert (
        subprocess.run(
            [sys.executable, "-m", "v2f.cli", "dataset", "make", "--n", "300", "--out", str(dataset)],
            capture_output=True,
        ).returncode
        == 0
    )
    every = variants()
    chosen = {name: every[name] for name in ("default", "prescott", "no-simd")}
    chosen["torch-avx2"] = every["default"] | {"ATEN_CPU_CAPABILITY": "avx2"}
    files = {}
    for name, env in chosen.items():
        out = tmp_path / name
        for command in (
            ["train", "--data", str(dataset), "--out", str(out / "model")],
            ["train-bc", str(bc_policy.parent / "data"), "--epochs", "300", "--out", str(out / "bc"), "--quiet"],
        ):
            done = subprocess.run([sys.executable, "-m", "v2f.cli", *command], env=env, capture_output=True, text=True)
            assert done.returncode == 0, done.stderr[-2000:]
        model_meta = json.loads((out / "model" / "metadata.json").read_text())
        files[name] = {
            "model": {k: v for k, v in model_meta.items() if k not in ("created", "versions")},
            "bc": hashlib.sha256((out / "bc" / "policy.safetensors").read_bytes()).hexdigest(),
        }
    differing = [name for name in files if files[name] != files["default"]]
    assert not differing, differing
