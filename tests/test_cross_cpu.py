"""The twin is the same on every CPU: the scene's compiled model and a fixed-force episode's states hash the same
under the CPU's default OpenBLAS kernel, under `OPENBLAS_CORETYPE=Prescott` (the oldest x86-64 kernel) and with
numpy's SIMD dispatch switched off (`NPY_DISABLE_CPU_FEATURES`), each in a fresh process."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.slow

# Builds three scenes (of three cultivars and hydrations) and prints a hash of every array of each compiled model,
# and the OpenBLAS kernel and numpy SIMD features in force.
FINGERPRINT = """
import hashlib, json
import numpy as np
from threadpoolctl import threadpool_info
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
from v2f.sim.config import SceneConfig
from v2f.sim.snapshot import make_twin

hashes = {}
for cultivar, hydration, seed in (("Ajwa", "Normal", 0), ("Sagai", "Dried", 5), ("Barhi", "Moistened", 11)):
    twin = make_twin(SceneConfig(), cultivar, hydration, seed)
    digest = hashlib.sha256()
    for name in sorted(n for n in dir(twin.model) if not n.startswith("_")):
        value = getattr(twin.model, name)
        if isinstance(value, np.ndarray):
            digest.update(name.encode() + np.ascontiguousarray(value).tobytes())
    digest.update(np.ascontiguousarray(twin.data.qpos).tobytes())  # after the settle on the stand
    hashes[f"{cultivar}-{hydration}-{seed}"] = digest.hexdigest()
blas = [i.get("architecture") for i in threadpool_info() if i.get("internal_api") == "openblas"]
simd = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
print(json.dumps({"models": hashes, "openblas": blas, "simd": simd}))
"""


def _dispatched_simd() -> str:
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f))


def _variants() -> dict[str, dict[str, str]]:
    base = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")}
    return {
        "default": base,
        "prescott": base | {"OPENBLAS_CORETYPE": "Prescott"},
        "no-simd": base | {"NPY_DISABLE_CPU_FEATURES": _dispatched_simd()},
    }


def _states_digest(run_dir) -> str:
    import hashlib

    digest = hashlib.sha256()
    with np.load(run_dir / "states.npz") as states:
        for name in sorted(states.files):
            digest.update(name.encode() + np.ascontiguousarray(states[name]).tobytes())
    return digest.hexdigest()


def test_the_scene_and_a_fixed_force_episode_are_identical_under_every_kernel(small_model_dir, tmp_path):
    prints, episodes = {}, {}
    for name, env in _variants().items():
        done = subprocess.run(
            [sys.executable, "-c", FINGERPRINT], env=env, capture_output=True, text=True, timeout=600, check=True
        )
        prints[name] = json.loads(done.stdout.strip().splitlines()[-1])
        out = tmp_path / name
        command = ["run", "--backend", "sim", "--policy", "fixed:0.3", "--cultivar", "Ajwa", "--seed", "0"]
        subprocess.run(
            [sys.executable, "-m", "v2f.cli", *command, "--model", str(small_model_dir), "--out", str(out)],
            env=env,
            capture_output=True,
            timeout=600,
            check=True,
        )
        episodes[name] = _states_digest(out)
    # The variants really ran different code: another BLAS kernel, and numpy without its dispatched SIMD.
    assert "Prescott" in prints["prescott"]["openblas"]
    if "Prescott" not in prints["default"]["openblas"]:  # a CPU whose own kernel is Prescott tests one kernel less
        assert prints["prescott"]["openblas"] != prints["default"]["openblas"]
    if prints["default"]["simd"]:
        assert prints["no-simd"]["simd"] == []
    assert prints["default"]["models"] == prints["prescott"]["models"] == prints["no-simd"]["models"]
    assert episodes["default"] == episodes["prescott"] == episodes["no-simd"], episodes
