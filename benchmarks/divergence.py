"""Where do two CPUs' twin episodes part? Runs one `v2f run --backend sim` episode under each of two environments
(an OpenBLAS kernel, numpy's SIMD dispatch, torch's CPU capability), logging every input that Python gives MuJoCo
before each `mj_step` call, and the physics state after it, then reports the first call at which they differ: which
input, the two values, and the call that wrote it.

Run: python benchmarks/divergence.py [--a OPENBLAS_CORETYPE=Prescott] [--b ''] -- --policy fixed:0.3 --cultivar Ajwa
     --seed 0 --model models/v2f
The arguments after `--` go to `v2f run --backend sim` (an --out is added). Exit 0 when the two runs are identical.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import traceback
from pathlib import Path

import numpy as np

# What Python writes into MuJoCo between steps: the controls, applied forces and the model fields the firmware sets.
DATA_INPUTS = ("ctrl", "qfrc_applied", "xfrc_applied", "mocap_pos", "mocap_quat", "eq_active")
MODEL_INPUTS = ("actuator_forcerange", "actuator_gainprm", "actuator_biasprm", "pair_solref", "pair_solimp")
STATE_OUTPUTS = ("qpos", "qvel", "act")


def _child(log_path: str, run_args: list[str]) -> int:
    """Run the episode with `SimWorld._mj_step` and the writers of `data.ctrl` instrumented."""
    import v2f.sim.backend as backend
    import v2f.sim.gripper as gripper

    log: dict[str, list] = {name: [] for name in (*DATA_INPUTS, *MODEL_INPUTS, *STATE_OUTPUTS, "time")}
    writers: list[str] = []  # the last writer of ctrl before each step
    last_writer = ["(none)"]

    def where() -> str:
        frames = [f for f in traceback.extract_stack()[:-2] if "/v2f/" in f.filename]
        return " <- ".join(f"{Path(f.filename).name}:{f.lineno} {f.name}" for f in reversed(frames[-4:]))

    original_step = backend.SimWorld._mj_step

    def logged_step(self, k: int) -> None:
        model, data = self.model, self.data
        log["time"].append(float(data.time))
        for name in DATA_INPUTS:
            log[name].append(np.array(getattr(data, name), float).ravel().copy())
        for name in MODEL_INPUTS:
            log[name].append(np.array(getattr(model, name), float).ravel().copy())
        writers.append(last_writer[0])
        original_step(self, k)
        for name in STATE_OUTPUTS:
            log[name].append(np.array(getattr(data, name), float).ravel().copy())

    original_command = backend.ArmServos.command

    def logged_command(self, q_rad):
        last_writer[0] = "arm: " + where() + f" raw={np.asarray(q_rad, float).tolist()!r}"
        return original_command(self, q_rad)

    original_firmware_step = gripper.RobotiqFirmware.step

    def logged_firmware_step(self, dt_s):
        before = float(self.data.ctrl[self.actuator])
        original_firmware_step(self, dt_s)
        if float(self.data.ctrl[self.actuator]) != before:
            last_writer[0] = "gripper firmware: " + where()

    backend.SimWorld._mj_step = logged_step
    backend.ArmServos.command = logged_command
    gripper.RobotiqFirmware.step = logged_firmware_step
    from v2f.cli import main

    code = 0
    try:
        main(["run", "--backend", "sim", *run_args])
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    arrays = {name: np.array(values) for name, values in log.items() if values}
    np.savez(log_path, writers=np.array(writers), **arrays)
    return code


def _environment(assignment: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")}
    for item in filter(None, assignment.split(",")):
        key, _, value = item.partition("=")
        env[key] = value
    return env


def _first_difference(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> str | None:
    calls = min(len(a["time"]), len(b["time"]))
    for call in range(calls):
        for name in (*DATA_INPUTS, *MODEL_INPUTS):
            if name not in a:
                continue
            x, y = a[name][call], b[name][call]
            if not np.array_equal(x, y):
                index = int(np.flatnonzero(x != y)[0])
                return (
                    f"input {name}[{index}] differs before mj_step call {call} (t = {a['time'][call]:.4f} s): "
                    f"{x[index]!r} against {y[index]!r} ({abs(x[index] - y[index]):.3g} apart)\n"
                    f"  written by (a): {a['writers'][call]}\n  written by (b): {b['writers'][call]}"
                )
        for name in STATE_OUTPUTS:
            if name in a and not np.array_equal(a[name][call], b[name][call]):
                index = int(np.flatnonzero(a[name][call] != b[name][call])[0])
                return (
                    f"state {name}[{index}] differs after mj_step call {call} (t = {a['time'][call]:.4f} s) with "
                    "identical inputs: inside MuJoCo"
                )
    if len(a["time"]) != len(b["time"]):
        return f"the runs have {len(a['time'])} and {len(b['time'])} mj_step calls, identical up to the shorter"
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a", default="OPENBLAS_CORETYPE=Prescott", help="environment of run a: KEY=VALUE,...")
    parser.add_argument("--b", default="", help="environment of run b (default: the CPU's own kernel)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("run_args", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    run_args = [a for a in args.run_args if a != "--"]
    if args.child:
        return _child(args.child, run_args)
    with tempfile.TemporaryDirectory() as tmp:
        logs = {}
        for label, assignment in (("a", args.a), ("b", args.b)):
            log = Path(tmp) / f"{label}.npz"
            out = Path(tmp) / f"run-{label}"
            command = [sys.executable, __file__, "--child", str(log), "--", *run_args, "--out", str(out)]
            subprocess.run(command, env=_environment(assignment), check=False)
            with np.load(log) as arrays:  # into memory: an NpzFile reads its zip member again at every access
                logs[label] = {name: arrays[name] for name in arrays.files}
            print(f"run {label} ({assignment or 'default'}): {len(logs[label]['time'])} mj_step calls")
        found = _first_difference(logs["a"], logs["b"])
    print(found or "identical: every input and state at every mj_step call")
    return 0 if found is None else 1


if __name__ == "__main__":
    sys.exit(main())
