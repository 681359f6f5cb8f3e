"""Benchmarks (not timed tests): dataset generation, the whole `v2f cv`, the twin's step rate and render times.

Run: python benchmarks/run.py [--n 500] [--only lab|ik|twin|vision|episode|campaign|hw|env] [--out benchmarks/results.json]
Targets from the issues: 500 samples in under 30 s; the full cv (16 models x 5 folds) in under 60 s, on 2 cores.
The hardware figures (the ur_rtde client against the UR emulator, a fault to the safe stop) hold the wall-clock
bounds that the tests leave out: a loaded machine stretches them, so they are figures, not pass/fail.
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
    _row(f"cv: {len(evaluation.seconds)} models x 5 folds + holdout (s)", cv, 60.0)
    for name, seconds in sorted(evaluation.seconds.items(), key=lambda kv: -kv[1]):
        _row(f"  cv: {name} (s)", seconds)
    return {
        "n": n,
        "seed": seed,
        "dataset_seconds": generation,
        "samples_per_second": n / generation,
        "cv_seconds": cv,
        "cv_seconds_per_model": evaluation.seconds,
    }


def bench_ik(seed: int) -> dict:
    """The closed-form UR10e IK: its error against the DH forward kinematics over random poses (every branch), and
    the time of one solve from the home pose and from a seed 1 mrad away (a linear move's knot)."""
    import numpy as np

    from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
    from v2f.robot.ur10e import HOME_Q, dh_forward_kinematics, ik_solutions, solve_ik, tool_pose

    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(500):
        target = dh_forward_kinematics(rng.uniform(-np.pi, np.pi, 6))
        worst = max([worst, *(float(np.abs(dh_forward_kinematics(q) - target).max()) for q in ik_solutions(target))])
    goal = np.asarray(HOME_Q) + rng.uniform(-0.3, 0.3, 6)
    target = tool_pose(goal, TOOL_OFFSET_M)
    timings = {}
    for name, q_seed in (("from home", HOME_Q), ("near the seed", goal + 1e-3)):
        start = time.perf_counter()
        for _ in range(200):
            solve_ik(target, q_seed, TOOL_OFFSET_M)
        timings[name] = (time.perf_counter() - start) / 200 * 1e6
    _row("ik: worst FK residual over 500 poses (pm)", worst * 1e12)
    for name, us in timings.items():
        _row(f"ik: one solve {name} (us)", us)
    return {"worst_residual": worst, "solve_us": timings}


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
        results[tag] = {
            "build_seconds": build,
            "steps_per_second": rate,
            "timestep_s": m.opt.timestep,
            "render_ms": {k: v * 1e3 for k, v in times.items()},
        }
    return results


def bench_vision(seed: int) -> dict:
    """Latency per frame on one core: classical segmentation with and without the active contour, and measurement."""
    import torch

    from v2f.vision.config import VisionConfig
    from v2f.vision.evaluate import evaluate_vision, summarise
    from v2f.vision.segment import ClassicalSegmenter

    torch.set_num_threads(1)
    config = VisionConfig()
    frame = evaluate_vision(20, seed + 1000, config, {"classical": ClassicalSegmenter(config)}, progress=False)
    table = summarise(frame)
    results = {}
    for refined in (False, True):
        row = table[(table.cultivar == "all") & (table.refined == refined)].iloc[0]
        tag = "with" if refined else "without"
        _row(f"vision: classical {tag} refinement (ms/frame)", row.latency_ms_median, 30.0)
        results[f"classical_{tag}_refinement_ms"] = float(row.latency_ms_median)
    return results


def bench_episode(seed: int) -> dict:
    """One twin episode: wall time, and the controller loop's step rate against raw mj_step on the same model."""
    import mujoco

    from v2f.control.episode import EpisodeConfig, run_episode
    from v2f.control.recorder import RecorderConfig
    from v2f.lab.dataset import make_dataset
    from v2f.model.proposed import V2FProposed

    model = V2FProposed(seed=seed).fit(make_dataset(300, seed, progress=False))
    metadata = {"eps_y_prior": model.eps_y_prior_}
    start = time.perf_counter()
    result = run_episode(EpisodeConfig(cultivar="Barhi", seed=seed), model, metadata, rescan_deformed=False)
    wall = time.perf_counter() - start
    log, world = result.log, result.world
    # The control loop runs from the approach to the re-scan: arm moves with IK, the gripper loop, no rendering.
    sim_span = log.phase_times_s["rescan"] - log.phase_times_s["approach"] - result.config.controller.rescan_delay_s
    wall_span = log.wall_times_s["rescan"] - log.wall_times_s["approach"]
    loop_rate = sim_span / world.model.opt.timestep / wall_span
    m, d = world.model, mujoco.MjData(world.model)
    steps = 20000
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    raw_rate = steps / (time.perf_counter() - t0)
    # The same episode recorded at the protocol boundary (25 Hz, the camera at 5 Hz): the recorder's cost.
    start = time.perf_counter()
    recorded = run_episode(
        EpisodeConfig(cultivar="Barhi", seed=seed), model, metadata, rescan_deformed=False, record=RecorderConfig()
    )
    wall_recorded = time.perf_counter() - start
    _row("episode: wall time, Barhi (s)", wall)
    _row("episode: wall time, recorded (s)", wall_recorded)
    _row("episode: recorder's cost (s per episode)", wall_recorded - wall)
    _row("episode: recorded frames, camera images", len(recorded.recorder))
    _row("episode: simulated time (s)", world.samples[-1].time_s)
    _row("episode: controller loop (steps/s)", loop_rate)
    _row("episode: loop / raw mj_step", loop_rate / raw_rate, 0.5)
    return {
        "wall_seconds": wall,
        "wall_seconds_recorded": wall_recorded,
        "recorded_frames": len(recorded.recorder),
        "sim_seconds": world.samples[-1].time_s,
        "loop_steps_per_second": loop_rate,
        "raw_steps_per_second": raw_rate,
        "ratio": loop_rate / raw_rate,
    }


def bench_env(seed: int) -> dict:
    """The dm_control grasp environment: reset time, and control steps per second (random and scripted actions)
    against the raw mj_step rate of the same model (one control step is 40 physics steps at 0.5 ms)."""
    import mujoco
    import numpy as np

    from v2f.control.scripted import ScriptedGrasp
    from v2f.sim.suite import GraspTaskConfig, load

    config = GraspTaskConfig(time_limit_s=6.0)
    env = load(config, seed=seed)
    start = time.perf_counter()
    resets = 5
    for _ in range(resets):
        env.reset()
    reset_s = (time.perf_counter() - start) / resets
    rng = np.random.default_rng(seed)
    rates = {}
    for name in ("random", "scripted"):
        step, steps = env.reset(), 0
        policy = ScriptedGrasp(config, 0.5) if name == "scripted" else None
        start = time.perf_counter()
        while not step.last():
            step = env.step(policy(step) if policy else rng.uniform(-1, 1, 7))
            steps += 1
        rates[name] = steps / (time.perf_counter() - start)
    m = env.physics.model.ptr
    d = mujoco.MjData(m)
    t0 = time.perf_counter()
    for _ in range(20000):
        mujoco.mj_step(m, d)
    raw = 20000 / (time.perf_counter() - t0)
    sub_steps = round(config.control_timestep_s / m.opt.timestep)
    _row("env: reset, new fruit (s)", reset_s)
    _row("env: control steps/s, random actions", rates["random"])
    _row("env: control steps/s, scripted grasp", rates["scripted"])
    _row("env: random / raw mj_step per control step", rates["random"] * sub_steps / raw, 0.8)
    return {
        "reset_seconds": reset_s,
        "steps_per_second": rates,
        "raw_steps_per_second": raw,
        "ratio_random": rates["random"] * sub_steps / raw,
    }


def bench_campaign(seed: int) -> dict:
    """Campaign throughput (rollouts/s, including worker start-up) with 1 and 2 workers on the CI policy campaign
    (every policy, both trained models copied in first so only the rollouts are timed)."""
    import shutil
    import tempfile

    from v2f.campaign.plan import CampaignConfig
    from v2f.campaign.runner import run_campaign
    from v2f.control.runs import train_default_model
    from v2f.model.v2f_model import V2FModel

    campaign = CampaignConfig.from_toml(Path("experiments/policy_smoke.toml"))
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        trained = Path(tmp) / "trained"
        train_default_model(trained / "model", n=300, seed=seed)
        train_default_model(trained / "model-paper", n=300, seed=seed, alpha=V2FModel().alpha)
        for workers in (1, 2):
            out = Path(tmp) / f"w{workers}"
            for name in ("model", "model-paper"):
                shutil.copytree(trained / name, out / name)
            start = time.perf_counter()
            rows = run_campaign(campaign, out, workers=workers, progress=False)
            seconds = time.perf_counter() - start
            results[workers] = len(rows) / seconds
            _row(f"campaign: {workers} worker(s) (rollouts/s)", results[workers])
    _row("campaign: 2 workers / 1 worker", results[2] / results[1], 1.6)
    return {"rollouts_per_second": results, "speedup": results[2] / results[1]}


def bench_hw(seed: int) -> dict:
    """The arm driver against the UR emulator (real ur_rtde client): connect time, the watch loop's cycle rate
    during a move (target 125 Hz: one 8 ms cycle), and the time from a fault to the safe stop."""
    import json
    import subprocess
    import sys
    import threading

    from v2f.hw.backend import dashboard_query
    from v2f.hw.ur_arm import URArm

    results = {}
    for fault in ("none", "kill", "freeze"):
        host = f"127.77.{seed % 250}.{len(results) + 1}"
        process = subprocess.Popen(
            [sys.executable, "-m", "v2f.hw.emulators.ur", "--host", host], stdout=subprocess.PIPE, text=True
        )
        json.loads(process.stdout.readline())
        arm = URArm(host, frequency_hz=125.0)
        start = time.perf_counter()
        arm.connect()
        connect_s = time.perf_counter() - start
        cycles = []
        arm.monitor = lambda cycles=cycles: cycles.append(time.perf_counter())
        pose = arm.observe().tcp_pose.copy()
        pose[2, 3] += 0.1
        injected = []

        def inject(fault=fault, host=host, process=process, injected=injected):
            time.sleep(0.5)
            injected.append(time.perf_counter())
            if fault == "kill":
                process.kill()
            else:
                dashboard_query(host, ["emulate freeze"])

        if fault != "none":
            threading.Thread(target=inject, daemon=True).start()
        try:
            arm.move_linear(pose, 0.1, 0.5)
        except Exception as exc:  # the fault ends the move
            results[f"{fault}_to_stop_s"] = time.perf_counter() - injected[0]
            results[f"{fault}_reason"] = str(exc)
        if fault == "none":
            rate = (len(cycles) - 1) / (cycles[-1] - cycles[0])
            results |= {"connect_s": connect_s, "watch_cycle_hz": rate}
            _row("hw: ur_rtde connect to the emulator (s)", connect_s)
            _row("hw: watch loop during a move (Hz)", rate, 125.0)
        else:
            _row(f"hw: {fault} -> safe stop (s)", results[f"{fault}_to_stop_s"], 0.2)
        arm.disconnect()
        process.kill()
        process.wait()
    return results


def bench_ur_client(seed: int) -> dict:
    """The real ur_rtde client against the UR emulator, in wall time (the tests check the controller's clock): a
    blocking 54 mm moveL at 0.1 m/s with 0.5 m/s^2 ramps (0.74 s planned), and a 50 ms RTDE watchdog's stop."""
    import json
    import subprocess
    import sys

    import numpy as np
    import rtde_control
    import rtde_receive

    host = f"127.78.{seed % 250}.1"
    command = [sys.executable, "-m", "v2f.hw.emulators.ur", "--host", host]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    json.loads(process.stdout.readline())
    try:
        receive = rtde_receive.RTDEReceiveInterface(host, 125.0)
        control = rtde_control.RTDEControlInterface(host, 125.0)
        goal = np.array(receive.getActualTCPPose()) + np.array([0.03, -0.02, 0.04, 0.0, 0.0, 0.0])
        start = time.perf_counter()
        control.moveL(goal.tolist(), 0.1, 0.5)
        move_s = time.perf_counter() - start
        control.setWatchdog(20.0)
        control.kickWatchdog()
        quiet = time.perf_counter()
        while control.isProgramRunning() and time.perf_counter() - quiet < 2.0:
            time.sleep(0.001)
        watchdog_s = time.perf_counter() - quiet
        control.disconnect()
        receive.disconnect()
    finally:
        process.kill()
        process.wait()
    _row("hw: blocking moveL, 54 mm (s)", move_s, 0.74)
    _row("hw: watchdog 50 ms, quiet -> program stopped (s)", watchdog_s, 0.05)
    return {"movel_54mm_seconds": move_s, "watchdog_stop_seconds": watchdog_s}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", choices=("lab", "ik", "twin", "vision", "episode", "campaign", "hw", "env"))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results.json"))
    args = parser.parse_args()

    print(f"{'figure':44s} {'value':>10s} {'target':>8s} {'ratio':>7s}")
    results = {}
    if args.only in (None, "lab"):
        results["lab"] = bench_lab(args.n, args.seed)
    if args.only in (None, "ik"):
        results["ik"] = bench_ik(args.seed)
    if args.only in (None, "twin"):
        results["twin"] = bench_twin(args.seed)
    if args.only in (None, "vision"):
        results["vision"] = bench_vision(args.seed)
    if args.only in (None, "episode"):
        results["episode"] = bench_episode(args.seed)
    if args.only in (None, "campaign"):
        results["campaign"] = bench_campaign(args.seed)
    if args.only in (None, "hw"):
        results["hw"] = bench_hw(args.seed) | {"ur_client": bench_ur_client(args.seed)}
    if args.only in (None, "env"):
        results["env"] = bench_env(args.seed)
    atomic_write_json(args.out, results)


if __name__ == "__main__":
    main()
