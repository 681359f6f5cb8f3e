"""The `v2f` command. User mistakes print one line `v2f: error: ...` and exit with status 2."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from v2f.errors import InputError


def _lab_config(args: argparse.Namespace):
    from v2f.config import build_config, read_toml_table
    from v2f.lab.compression import CompressionTestConfig

    source = str(args.config) if args.config else "config"
    return build_config(CompressionTestConfig, read_toml_table(args.config, "lab"), args.set, source)


def cmd_dataset_make(args: argparse.Namespace) -> int:
    from v2f.io import atomic_write_json, atomic_write_text
    from v2f.lab.dataset import dataset_metadata, make_dataset, to_csv_text

    config = _lab_config(args)
    frame = make_dataset(args.n, args.seed, config, progress=not args.quiet)
    metadata = dataset_metadata(args.n, args.seed, config)
    atomic_write_text(args.out, to_csv_text(frame))
    atomic_write_json(args.out.with_suffix(args.out.suffix + ".meta.json"), metadata)
    print(f"wrote {len(frame)} samples to {args.out} (seed {args.seed})")
    return 0


def cmd_dataset_validate(args: argparse.Namespace) -> int:
    from v2f.lab.dataset import load_dataset

    frame = load_dataset(args.file)
    groups = frame.groupby(["date_type", "hydration_state"]).ngroups
    print(f"{args.file}: valid, {len(frame)} samples in {groups} (date_type, hydration_state) groups")
    return 0


def cmd_dataset_describe(args: argparse.Namespace) -> int:
    from v2f.lab.dataset import describe, load_dataset

    table = describe(load_dataset(args.file))
    if args.json:
        records = table.reset_index().to_dict(orient="records")
        print(json.dumps(records, indent=2))
    else:
        import pandas as pd

        with pd.option_context("display.width", 200, "display.max_columns", 40):
            print(table.round(3).to_string())
    return 0


def cmd_dataset_plot_curve(args: argparse.Namespace) -> int:
    from v2f.lab.detect import detect_points, read_curve_csv, write_curve_csv
    from v2f.plots import plot_force_deformation

    if args.curve is not None:
        curve, title = read_curve_csv(args.curve), f"{args.curve.name}"
        points = detect_points(curve, source=str(args.curve))
    else:
        from v2f.lab.dataset import simulate_samples

        if args.sample < 0:
            raise InputError(f"--sample: must be a sample index >= 0, got {args.sample}")
        fruits, curves, rows = simulate_samples(args.seed, [args.sample], _lab_config(args))
        curve, fruit = curves[0], fruits[0]
        points = detect_points(curve, source=f"sample {args.sample}")
        title = f"{rows[0]['sample_id']} (seed {args.seed}): {fruit.cultivar}, {fruit.hydration}"
    plot_force_deformation(curve, points, args.out, title)
    if args.save_csv is not None:
        write_curve_csv(curve, args.save_csv)
    rupture = points.rupture
    summary = {
        "linear_limit": {"D_mm": points.linear_limit.deformation_m * 1e3, "F_N": points.linear_limit.force_n},
        "bioyield": {"D_mm": points.bioyield.deformation_m * 1e3, "F_N": points.bioyield.force_n},
        "rupture": None if rupture is None else {"D_mm": rupture.deformation_m * 1e3, "F_N": rupture.force_n},
        "figure": str(args.out),
    }
    print(json.dumps(summary, indent=2))
    return 0


def _data_hash(path: Path) -> str:
    from v2f.model.artifacts import sha256_file

    return sha256_file(path)


def _run_dir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def cmd_train(args: argparse.Namespace) -> int:
    from v2f.lab.dataset import load_dataset
    from v2f.model.artifacts import save_model
    from v2f.model.v2f_model import V2FModel

    frame = load_dataset(args.data)
    model = V2FModel(alpha=args.alpha, seed=args.seed, n_members=args.members).fit(frame)
    eps_prior = {
        "by_group": {f"{c}/{h}": float(v) for (c, h), v in frame.groupby(["date_type", "hydration_state"])["eps_y"].median().items()},
        "by_cultivar": {c: float(v) for c, v in frame.groupby("date_type")["eps_y"].median().items()},
    }  # fmt: skip
    save_model(model, args.out, {"data": {"path": str(args.data), "sha256": _data_hash(args.data), "rows": len(frame)},
                                 "eps_y_prior": eps_prior})  # fmt: skip
    print(
        f"trained V2F (alpha {args.alpha}, seed {args.seed}, {args.members} members) on {len(frame)} samples -> {args.out}"
    )
    return 0


def write_evaluation(evaluation, out: Path, meta: dict) -> None:
    from v2f.io import atomic_write_json, atomic_write_text
    from v2f.model.evaluate import PROPOSED
    from v2f.plots import plot_fold_summary

    table = evaluation.table
    atomic_write_text(out / "table1.csv", table.to_csv(index=False, float_format="%.4f"))
    atomic_write_text(out / "folds.csv", evaluation.folds.to_csv(index=False, float_format="%.4f"))
    atomic_write_text(out / "table1.md", _markdown(table, evaluation.holdout_groups))
    atomic_write_json(out / "results.json", {**meta, "holdout_groups": evaluation.holdout_groups,
                                             "interval_calibration": evaluation.calibration,
                                             "seconds_per_model": evaluation.seconds,
                                             "table1": table.to_dict(orient="records")})  # fmt: skip
    plot_fold_summary(evaluation.folds, PROPOSED, out / "fold_summary.png")


def _markdown(table, holdout_groups: list[str]) -> str:
    lines = [f"Validation split: held-out groups {', '.join(holdout_groups)}. CV: 5-fold GroupKFold.", "",
             "| Model | Val RMSE (kPa) | Val R2 | Val MAE (kPa) | CV R2 mean | CV R2 std |", "|---|---|---|---|---|---|"]  # fmt: skip
    for r in table.itertuples():
        lines.append(
            f"| {r.model} | {r.val_rmse_kPa:.3f} | {r.val_r2:.3f} | {r.val_mae_kPa:.3f} | {r.cv_r2_mean:.3f} | {r.cv_r2_std:.3f} |"
        )
    return "\n".join(lines) + "\n"


def cmd_cv(args: argparse.Namespace) -> int:
    from v2f.lab.dataset import load_dataset
    from v2f.model.evaluate import evaluate

    frame = load_dataset(args.data)
    evaluation = evaluate(frame, alpha=args.alpha, seed=args.seed, progress=not args.quiet)
    out = _run_dir(args.out)
    write_evaluation(evaluation, out, {"data": str(args.data), "data_sha256": _data_hash(args.data),
                                       "alpha": args.alpha, "seed": args.seed})  # fmt: skip
    print(_markdown(evaluation.table, evaluation.holdout_groups))
    print(f"interval calibration: {evaluation.calibration}")
    print(f"wrote {out}/table1.csv, table1.md, folds.csv, results.json, fold_summary.png")
    return 0


def _float_list(text: str, option: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{option}: expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise InputError(f"{option}: empty list")
    return values


def cmd_ablate_alpha(args: argparse.Namespace) -> int:
    from v2f.config import read_toml_table
    from v2f.io import atomic_write_json, atomic_write_text
    from v2f.lab.dataset import load_dataset
    from v2f.model.ablation import ablate_alpha, summarise
    from v2f.plots import plot_alpha_ablation

    table = read_toml_table(args.config, "ablation")  # experiment configs; explicit flags win
    unknown = set(table) - {"alphas", "seeds", "members", "seed"}
    if unknown:
        raise InputError(f"{args.config}: unknown [ablation] keys {', '.join(sorted(unknown))}")
    defaults = {"alphas": "0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1", "seeds": 3, "members": 1, "seed": 0}
    for key, default in defaults.items():
        if getattr(args, key) is None:
            value = table.get(key, default)
            setattr(args, key, ",".join(map(str, value)) if isinstance(value, list) else value)
    alphas = _float_list(str(args.alphas), "--alphas")
    if any(not 0.0 <= a <= 1.0 for a in alphas):
        raise InputError(f"--alphas: every alpha must lie in [0, 1], got {args.alphas}")
    if args.seeds < 1:
        raise InputError(f"--seeds: need at least one seed, got {args.seeds}")
    frame = load_dataset(args.data)
    seeds = list(range(args.seed, args.seed + args.seeds))
    runs = ablate_alpha(frame, alphas, seeds, n_members=args.members, progress=not args.quiet)
    summary = summarise(runs)
    out = _run_dir(args.out)
    atomic_write_text(out / "ablation_runs.csv", runs.to_csv(index=False, float_format="%.4f"))
    atomic_write_text(out / "ablation.csv", summary.to_csv(index=False, float_format="%.4f"))
    atomic_write_json(out / "ablation.json", {"data": str(args.data), "data_sha256": _data_hash(args.data),
                                              "seeds": seeds, "members": args.members,
                                              "summary": summary.to_dict(orient="records")})  # fmt: skip
    plot_alpha_ablation(summary, out / "alpha_ablation.png")
    print(summary.round(4).to_string(index=False))
    print(f"wrote {out}/ablation.csv, ablation_runs.csv, ablation.json, alpha_ablation.png")
    return 0


def _measurement_row(args: argparse.Namespace, metadata: dict) -> dict:
    from v2f.lab.priors import CULTIVARS, HYDRATION_STATES

    if args.cultivar not in CULTIVARS:
        raise InputError(f"--cultivar: unknown cultivar {args.cultivar!r} (expected one of {', '.join(CULTIVARS)})")
    if args.hydration not in HYDRATION_STATES:
        raise InputError(
            f"--hydration: unknown state {args.hydration!r} (expected one of {', '.join(HYDRATION_STATES)})"
        )
    row = {"date_type": args.cultivar, "hydration_state": args.hydration}
    if args.measurement is not None:
        from v2f.vision.io import read_measurement

        row |= read_measurement(args.measurement)
    else:
        missing = [flag for flag, value in (("--y0", args.y0), ("--z0", args.z0), ("--a0", args.a0)) if value is None]
        if missing:
            raise InputError(f"{', '.join(missing)}: required without --measurement")
        row |= {"Y0_cm": args.y0, "Z0_cm": args.z0, "A0_cm2": args.a0}
    for key in ("Y0_cm", "Z0_cm", "A0_cm2"):
        value = row[key]
        if not isinstance(value, int | float) or not value > 0 or value != value or value == float("inf"):
            raise InputError(f"{key}: must be a positive finite number, got {value!r}")
    row.setdefault("V0_cm3", 2.0 / 3.0 * row["A0_cm2"] * row["Y0_cm"])
    if args.eps_y is not None:
        if not args.eps_y > 0:
            raise InputError(f"--eps-y: must be a positive percentage, got {args.eps_y}")
        row["eps_y"] = args.eps_y
    else:
        prior = metadata["eps_y_prior"]
        row["eps_y"] = prior["by_group"].get(f"{args.cultivar}/{args.hydration}", prior["by_cultivar"][args.cultivar])
    return row


def cmd_predict(args: argparse.Namespace) -> int:
    from v2f.config import build_config, read_toml_table
    from v2f.model.artifacts import load_model
    from v2f.model.setpoint import GraspEnvelopeConfig, compute_setpoint

    model, metadata = load_model(args.model)
    row = _measurement_row(args, metadata)
    source = str(args.config) if args.config else "config"
    envelope = build_config(GraspEnvelopeConfig, read_toml_table(args.config, "envelope"), args.set, source)
    setpoint = compute_setpoint(model, row, envelope)
    print(json.dumps(setpoint.to_json(), indent=2))
    if not setpoint.feasible:
        print(f"v2f: refused: {setpoint.reason}", file=sys.stderr)
        return 3
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The paper's experiment in the twin: one episode per cultivar at Normal hydration, Table III, a recording."""
    from v2f.control.episode import run_episode
    from v2f.control.runs import episode_config, load_or_train, table3_csv
    from v2f.io import atomic_write_json, atomic_write_text
    from v2f.plots import plot_force_traces
    from v2f.viz.rerun_log import write_recording

    out = _run_dir(args.out)
    (model, metadata), model_dir = load_or_train(args.model, out)
    results, rows = {}, []
    for cultivar in ("Ajwa", "Barhi", "Sagai"):
        config = episode_config(cultivar, "Normal", args.seed, args.config, args.set)
        result = run_episode(config, model, metadata)
        results[cultivar] = result
        rows.append(result.table_row())
        atomic_write_json(out / "episodes" / f"{cultivar}.json", result.to_json())
        print(f"{cultivar}: {result.log.outcome}" + (f" ({result.log.reason})" if result.log.reason else ""))
    atomic_write_text(out / "table3.csv", table3_csv(rows))
    write_recording(out / "demo.rrd", results)
    plot_force_traces(results, out / "force_traces.png")
    print("Table III (twin analogue):")
    print(table3_csv(rows), end="")
    print(f"wrote {out}: table3.csv, episodes/*.json, force_traces.png, demo.rrd (open with: rerun "
          f"{out / 'demo.rrd'}), {model_dir}")  # fmt: skip
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from v2f.control.episode import run_episode
    from v2f.control.runs import episode_config, load_or_train, save_run
    from v2f.hw.config import split_overrides

    if args.backend not in ("sim", "hw"):
        raise InputError(f"--backend {args.backend}: expected sim (the twin) or hw (the workcell, or its emulators)")
    hw_overrides, episode_overrides = split_overrides(args.set)
    config = episode_config(args.cultivar, args.hydration, args.seed, args.config, episode_overrides)
    if args.backend == "hw":
        return _run_hw(args, config, hw_overrides)
    if hw_overrides or args.emulate:
        raise InputError("--backend sim: hardware settings and --emulate belong to --backend hw")
    out = _run_dir(args.out)
    (model, metadata), model_dir = load_or_train(args.model, out)
    result = run_episode(config, model, metadata)
    save_run(result, model_dir, out)
    print(json.dumps(result.table_row()))
    print(f"wrote {out}: run.json, result.json, states.npz, episode.rrd")
    return 0 if result.checks.get("success") else 1


def _run_hw(args: argparse.Namespace, config, hw_overrides: list[str]) -> int:
    from dataclasses import replace

    from v2f.control.runs import load_or_train
    from v2f.hw.config import load_hw_config
    from v2f.hw.run import emulated_workcell, emulator_summary, run_hw_episode
    from v2f.io import atomic_write_json

    if args.config is None and not args.emulate:
        raise InputError("--backend hw: give the cell's --config (see hw/example.toml), or --emulate for a dry run")
    out = _run_dir(args.out)
    (model, metadata), model_dir = load_or_train(args.model, out)
    if args.emulate:
        with emulated_workcell(config, out / "emulator", args.emulator_host, args.config) as ready:
            generated = Path(ready["config"])
            hw = load_hw_config(generated, [o for o in hw_overrides if not o.startswith("safety.")])
            # The cell's own safety limits (from --config, else the defaults) apply to the dry run too.
            safety_overrides = [o for o in hw_overrides if o.startswith("safety.")]
            hw = replace(hw, safety=load_hw_config(args.config or generated, safety_overrides).safety)
            result = run_hw_episode(hw, config, model, metadata)
            result["emulator"] = emulator_summary(args.emulator_host)
    else:
        result = run_hw_episode(load_hw_config(args.config, hw_overrides), config, model, metadata)
    result["model"] = str(model_dir)
    atomic_write_json(out / "result.json", result)
    log = result["log"]
    print(json.dumps({"backend": "hw", "outcome": log["outcome"], "reason": log["reason"],
                      "hold_force_N": round(log["hold_force_n"], 4), "safety_trips": len(result["safety"])}))  # fmt: skip
    print(f"wrote {out / 'result.json'}")
    return 0 if log["outcome"] == "placed" else 1


def cmd_hw_probe(args: argparse.Namespace) -> int:
    from v2f.hw.backend import probe

    if not (args.robot_host or args.gripper or args.loadcell):
        raise InputError("hw probe: name at least one device (--robot-host, --gripper, --loadcell)")
    report, failures = probe(args.robot_host, args.gripper, args.loadcell)
    print(json.dumps(report, indent=2))
    for reason in failures:
        print(f"v2f: error: {reason}", file=sys.stderr)
    return 1 if failures else 0


def cmd_hw_emulate(args: argparse.Namespace) -> int:
    import signal
    import threading

    from v2f.control.runs import episode_config
    from v2f.hw.emulators.workcell import Workcell

    scene = episode_config(args.cultivar, args.hydration, args.seed, args.config, []).scene
    try:
        workcell = Workcell(scene, args.cultivar, args.hydration, args.seed, args.dir, host=args.host)
    except OSError as exc:
        raise InputError(f"--host {args.host}: cannot serve the emulators there ({exc.strerror})") from None
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print(json.dumps({"ready": True, "host": args.host, "config": str(workcell.config.source),
                      "loadcell": workcell.loadcell.url, "gripper_rtu": workcell.modbus.url}), flush=True)  # fmt: skip
    with contextlib.suppress(KeyboardInterrupt):
        workcell.run(stop)
    return 0


def cmd_handoff(args: argparse.Namespace) -> int:
    from v2f.control.episode import run_episode
    from v2f.control.runs import episode_config, load_or_train, save_run
    from v2f.hw.config import load_hw_config, split_overrides
    from v2f.hw.run import handoff_checks
    from v2f.io import atomic_write_json

    hw_overrides, episode_overrides = split_overrides(args.set)
    hw = load_hw_config(args.config, hw_overrides)
    config = episode_config(args.cultivar, args.hydration, args.seed, args.config, episode_overrides)
    out = _run_dir(args.out)
    rows = handoff_checks(hw, config)
    for row in rows:
        print(f"{'ok  ' if row['ok'] else 'FAIL'}  {row['check']}: twin {row['twin']}, cell {row['cell']}"
              + (f"  ({row['note']})" if not row["ok"] and row["note"] else ""))  # fmt: skip
    report = {"checks": rows, "twin": None, "hw": None}
    if not all(r["ok"] for r in rows):
        atomic_write_json(out / "handoff.json", report)
        raise InputError(f"--config {args.config}: the twin and the cell disagree; see the FAIL lines above")
    (model, metadata), model_dir = load_or_train(args.model, out)
    twin = run_episode(config, model, metadata)
    save_run(twin, model_dir, out / "twin")
    report["twin"] = twin.table_row() | {"outcome": twin.log.outcome, "reason": twin.log.reason}
    print(f"twin: {json.dumps(report['twin'])}")
    ok = bool(twin.checks.get("success"))
    if ok and args.run_hw:
        hw_args = argparse.Namespace(**(vars(args) | {"out": out / "hw", "backend": "hw"}))
        status = _run_hw(hw_args, config, hw_overrides)
        hw_log = json.loads((out / "hw" / "result.json").read_text())["log"]
        hold_twin, hold_hw = twin.log.hold_force_n, hw_log["hold_force_n"]
        # The twin computed the targets; the cell executed them: the same outcome and hold force within 15 %.
        agree = hw_log["outcome"] == twin.log.outcome and abs(hold_hw - hold_twin) <= 0.15 * hold_twin
        report["hw"] = {"outcome": hw_log["outcome"], "reason": hw_log["reason"], "hold_force_N": hold_hw,
                        "F_set_N": (hw_log["setpoint"] or {}).get("F_set_N"), "twin_hold_force_N": hold_twin,
                        "agrees_with_twin": agree}  # fmt: skip
        print(f"cell: {json.dumps(report['hw'])}")
        ok = status == 0 and agree
    atomic_write_json(out / "handoff.json", report)
    print(f"wrote {out / 'handoff.json'}")
    return 0 if ok else 1


def cmd_replay(args: argparse.Namespace) -> int:
    from v2f.control.runs import replay

    identical, message = replay(args.run_dir)
    print(message)
    return 0 if identical else 1


def _scene_config(args: argparse.Namespace):
    from v2f.config import build_config, read_toml_table
    from v2f.sim.config import SceneConfig

    source = str(args.config) if args.config else "config"
    config = build_config(SceneConfig, read_toml_table(args.config, "scene"), args.set, source)
    config.validate(source)
    return config


def cmd_sim_render(args: argparse.Namespace) -> int:
    from v2f.sim.snapshot import make_twin, render_to_dir

    twin = make_twin(_scene_config(args), args.cultivar, args.hydration, args.seed)
    written = render_to_dir(twin, args.seed, args.out)
    print(f"wrote {', '.join(p.name for p in written)} to {args.out}")
    return 0


def cmd_sim_export(args: argparse.Namespace) -> int:
    from v2f.sim.snapshot import export_scene, make_twin

    twin = make_twin(_scene_config(args), args.cultivar, args.hydration, args.seed)
    path = export_scene(twin, args.out)
    print(f"wrote {path} and {len(twin.assets)} asset files; open it with: python -m mujoco.viewer --mjcf {path}")
    return 0


def cmd_sim_rollout(args: argparse.Namespace) -> int:
    from v2f.config import build_sections
    from v2f.control import env_rollouts as rollouts
    from v2f.control.runs import load_or_train
    from v2f.io import atomic_write_json, atomic_write_text
    from v2f.model.setpoint import GraspEnvelopeConfig
    from v2f.sim.config import SceneConfig
    from v2f.sim.suite import GraspTaskConfig, load

    if args.episodes < 1:
        raise InputError(f"--episodes {args.episodes}: expected at least 1")
    rollouts.check_policy(args.policy, args.hold_force)
    defaults = {"task": GraspTaskConfig(), "scene": SceneConfig(pad_friction=0.5),
                "envelope": GraspEnvelopeConfig(friction_coefficient=0.5)}  # fmt: skip
    parts = build_sections(defaults, args.config, args.set)
    source = str(args.config) if args.config else "config"
    parts["task"].validate(source)
    parts["scene"].validate(source)
    out = _run_dir(args.out)
    model = metadata = model_dir = None
    if args.policy == "v2f":
        (model, metadata), model_dir = load_or_train(args.model, out)
    env = load(parts["task"], parts["scene"], seed=args.seed)
    results = rollouts.run_env_rollouts(env, args.policy, args.episodes, args.seed, args.hold_force, model, metadata,
                                        parts["envelope"], progress=True)  # fmt: skip
    atomic_write_text(out / "episodes.csv", rollouts.episodes_csv(results))
    config = rollouts.rollout_config(env, args.policy, args.episodes, args.seed, args.hold_force, model_dir,
                                     parts["envelope"])  # fmt: skip
    atomic_write_json(out / "results.json", {"config": config, "summary": rollouts.summary(results)})
    rollouts.plot_env_rollouts(results, out / "rollouts.png")
    print(rollouts.episodes_csv(results), end="")
    print(f"wrote {out}: episodes.csv, results.json, rollouts.png")
    return 0


def _vision_config(args: argparse.Namespace):
    from v2f.config import build_config, read_toml_table
    from v2f.vision.config import VisionConfig

    source = str(args.config) if args.config else "config"
    config = build_config(VisionConfig, read_toml_table(args.config, "vision"), args.set, source)
    config.validate(source)
    return config


def cmd_vision_measure(args: argparse.Namespace) -> int:
    from v2f.vision.io import read_depth, read_intrinsics, read_rgb
    from v2f.vision.measure import stereo_depth
    from v2f.vision.pipeline import measure_frame
    from v2f.vision.segment import make_segmenter

    config = _vision_config(args)
    intrinsics = read_intrinsics(args.intrinsics)
    left = read_rgb(args.left)
    if args.depth is not None:
        depth = read_depth(args.depth)
    elif args.right is not None:
        right = read_rgb(args.right)
        if right.shape != left.shape:
            raise InputError(f"{args.right}: size {right.shape[1]}x{right.shape[0]} differs from the left image's")
        depth = stereo_depth(left, right, intrinsics)
    else:
        raise InputError("--right or --depth: one is needed for metric size")
    detections = measure_frame(left, depth, intrinsics, config, make_segmenter(config), source=str(args.left))
    records = [d.measurement.to_json() | {"score": d.score} for d in detections]
    print(json.dumps(records[0] if config.multiple == "refuse" else records, indent=2))
    return 0


def cmd_vision_eval(args: argparse.Namespace) -> int:
    from v2f.io import atomic_write_text
    from v2f.vision.evaluate import default_segmenters, evaluate_vision, summarise

    config = _vision_config(args)
    frame = evaluate_vision(args.n, args.seed, config, default_segmenters(config), progress=not args.json)
    table = summarise(frame)
    if args.out:
        atomic_write_text(args.out, frame.to_csv(index=False))
    if args.json:
        print(json.dumps({"n": args.n, "seed": args.seed, "summary": table.to_dict(orient="records")}, indent=2))
    else:
        import pandas as pd

        with pd.option_context("display.width", 220, "display.max_columns", 20):
            print(table.round(3).to_string(index=False))
    return 0


def cmd_vision_train(args: argparse.Namespace) -> int:
    from v2f.vision.maskrcnn import TrainConfig, train

    config = TrainConfig(backbone=args.backbone, n_images=args.n_images, epochs=args.epochs,
                         batch_size=args.batch_size, learning_rate=args.lr, patience=args.patience,
                         image_scale=args.scale, seed=args.seed, init_weights=str(args.init_weights or ""))  # fmt: skip
    history = train(config, args.out)
    best = min(history, key=lambda r: r["val_total"])
    print(f"wrote {args.out}: best.pt (epoch {best['epoch']}, validation loss {best['val_total']:.4f}), last.pt, "
          "history.csv")  # fmt: skip
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    from v2f.campaign.plan import CampaignConfig, plan
    from v2f.campaign.runner import run_campaign

    campaign = CampaignConfig.from_toml(args.config)
    out = args.out or Path("runs") / campaign.name
    rows = run_campaign(campaign, out, args.workers, args.ray, args.limit)
    total = len(plan(campaign))
    done = {r["rollout_id"] for r in rows}
    rate = sum(r["success"] for r in rows) / max(len(rows), 1)
    print(f"{campaign.name}: {len(done)}/{total} rollouts in {out / 'results.jsonl'}, success {rate:.3f}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from v2f.campaign.report import build_report

    html_path, md_path = build_report(args.run_dir)
    print(f"wrote {html_path} and {md_path}")
    return 0


def _add_episode_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, help="TOML file with [scene], [vision], [envelope], [controller] tables")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one setting, e.g. envelope.safety_factor=0.8")  # fmt: skip


def _add_emulate_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--emulate", action="store_true",
                   help="hw backend dry run: start the twin-backed emulators of every device first")  # fmt: skip
    p.add_argument("--emulator-host", default="127.0.0.1", help="address the emulators serve on")


def _add_scene_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cultivar", default="Ajwa")
    p.add_argument("--hydration", default="Normal")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True, help="directory to write")
    p.add_argument("--config", type=Path, help="TOML file; its [scene] table sets the twin scene")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one [scene] setting")


def _add_lab_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, help="TOML file; its [lab] table sets the compression test")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one [lab] setting")


def _add_fit_options(p: argparse.ArgumentParser, out_help: str) -> None:
    p.add_argument("--data", type=Path, required=True, help="dataset CSV")
    p.add_argument("--out", type=Path, required=True, help=out_help)
    p.add_argument("--alpha", type=float, default=0.2, help="weight of the physics loss")
    p.add_argument("--seed", type=int, default=0)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="v2f", description="V2F: vision-to-force grasping of date fruits")
    sub = parser.add_subparsers(dest="command", required=True)

    dataset = sub.add_parser("dataset", help="generate, check and inspect compression datasets")
    dsub = dataset.add_subparsers(dest="dataset_command", required=True)
    make = dsub.add_parser("make", help="run the virtual compression lab")
    make.add_argument("--n", type=int, default=500, help="number of samples (default 500)")
    make.add_argument("--seed", type=int, default=0)
    make.add_argument("--out", type=Path, required=True, help="CSV to write (a .meta.json goes beside it)")
    make.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_lab_options(make)
    make.set_defaults(func=cmd_dataset_make)

    validate = dsub.add_parser("validate", help="check a dataset CSV against the schema")
    validate.add_argument("file", type=Path)
    validate.set_defaults(func=cmd_dataset_validate)

    desc = dsub.add_parser("describe", help="counts and means per (date_type, hydration_state)")
    desc.add_argument("file", type=Path)
    desc.add_argument("--json", action="store_true")
    desc.set_defaults(func=cmd_dataset_describe)

    plot = dsub.add_parser("plot-curve", help="force-deformation figure with LL, y and R marked")
    source = plot.add_mutually_exclusive_group()
    source.add_argument("--curve", type=Path, help="CSV with time_s, force_N, deformation_mm (a real test)")
    source.add_argument("--sample", type=int, default=0, help="index of a lab sample to regenerate (default 0)")
    plot.add_argument("--seed", type=int, default=0, help="the dataset's seed, with --sample")
    plot.add_argument("--out", type=Path, required=True, help="PNG to write")
    plot.add_argument("--save-csv", type=Path, help="also write the curve as CSV")
    _add_lab_options(plot)
    plot.set_defaults(func=cmd_dataset_plot_curve)

    train = sub.add_parser("train", help="fit the V2F model and save its artifacts")
    _add_fit_options(train, "model directory")
    train.add_argument("--members", type=int, default=5, help="ensemble size for the uncertainty")
    train.set_defaults(func=cmd_train)

    cv = sub.add_parser("cv", help="Table I: V2F against the 12 baselines under GroupKFold")
    _add_fit_options(cv, "run directory")
    cv.add_argument("--quiet", action="store_true")
    cv.set_defaults(func=cmd_cv)

    ablate = sub.add_parser("ablate-alpha", help="CV R2 against the physics-loss weight alpha")
    ablate.add_argument("--data", type=Path, required=True)
    ablate.add_argument("--alphas", help="comma-separated (default 0,0.1,...,1)")
    ablate.add_argument("--seeds", type=int, help="number of seeds (default 3)")
    ablate.add_argument("--seed", type=int, help="first seed (default 0)")
    ablate.add_argument("--members", type=int, help="ensemble members per fit (default 1)")
    ablate.add_argument("--config", type=Path, help="TOML with an [ablation] table (experiments/alpha_ablation.toml)")
    ablate.add_argument("--out", type=Path, required=True)
    ablate.add_argument("--quiet", action="store_true")
    ablate.set_defaults(func=cmd_ablate_alpha)

    predict = sub.add_parser("predict", help="safe grasp force set-point for one fruit, as JSON")
    predict.add_argument("--model", type=Path, required=True)
    predict.add_argument("--cultivar", required=True)
    predict.add_argument("--hydration", required=True)
    predict.add_argument("--y0", type=float, help="width Y0 (cm)")
    predict.add_argument("--z0", type=float, help="length Z0 (cm)")
    predict.add_argument("--a0", type=float, help="projected area A0 (cm^2)")
    predict.add_argument("--eps-y", type=float, help="strain at bioyield (percent); default: the training prior")
    predict.add_argument("--measurement", type=Path, help="JSON from `v2f vision measure` (Y0_cm, Z0_cm, A0_cm2)")
    predict.add_argument("--config", type=Path, help="TOML file; its [envelope] table sets the grasp envelope")
    predict.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override one [envelope] setting"
    )
    predict.set_defaults(func=cmd_predict)

    sim = sub.add_parser("sim", help="the digital twin: render a scene, export its MJCF, roll out its dm_env")
    ssub = sim.add_subparsers(dest="sim_command", required=True)
    render = ssub.add_parser("render", help="stereo RGB, depth, mask and ground truth of one settled scene")
    _add_scene_options(render)
    render.set_defaults(func=cmd_sim_render)
    export = ssub.add_parser("export", help="the assembled scene as a self-contained scene.xml with its assets")
    _add_scene_options(export)
    export.set_defaults(func=cmd_sim_export)
    rollout = ssub.add_parser("rollout", help="episodes of the dm_control grasp environment under a reference policy")
    rollout.add_argument("--policy", default="v2f", help="v2f (hold at the model's F_set), fixed, or random")
    rollout.add_argument("--hold-force", type=float, help="with --policy fixed: the force (N) held on every fruit")
    rollout.add_argument("--model", type=Path, help="V2F model directory (default: train one into OUT/model)")
    rollout.add_argument("--episodes", type=int, default=3)
    rollout.add_argument("--seed", type=int, default=0, help="draws the fruits, the noise and random actions")
    rollout.add_argument("--out", type=Path, required=True, help="run directory")
    rollout.add_argument("--config", type=Path, help="TOML file with [task], [scene] and [envelope] tables")
    rollout.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                         help="override one setting, e.g. task.time_limit_s=6")  # fmt: skip
    rollout.set_defaults(func=cmd_sim_rollout)

    vision = sub.add_parser("vision", help="segment, refine and measure a date from images")
    vsub = vision.add_subparsers(dest="vision_command", required=True)
    measure = vsub.add_parser("measure", help="Y0, Z0, A0, V0 of the date in an image, as JSON")
    measure.add_argument("--left", type=Path, required=True, help="left (reference) RGB image")
    measure.add_argument("--right", type=Path, help="right image of a rectified pair: depth by StereoSGBM")
    measure.add_argument("--depth", type=Path, help="depth of the left image (.npy, metres along the optical axis)")
    measure.add_argument("--intrinsics", type=Path, required=True, help="intrinsics.json (v2f sim render writes one)")
    measure.add_argument("--config", type=Path, help="TOML file; its [vision] table sets the pipeline")
    measure.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one setting")
    measure.set_defaults(func=cmd_vision_measure)
    vtrain = vsub.add_parser("train", help="train Mask R-CNN on twin renders and their ground-truth masks")
    vtrain.add_argument("--n-images", type=int, default=200)
    vtrain.add_argument("--epochs", type=int, default=100)
    vtrain.add_argument("--out", type=Path, required=True, help="checkpoint directory")
    vtrain.add_argument("--backbone", default="resnet50", help="resnet50 (the paper's) or resnet18 (lighter)")
    vtrain.add_argument("--batch-size", type=int, default=2)
    vtrain.add_argument("--lr", type=float, default=0.001)
    vtrain.add_argument("--patience", type=int, default=5, help="early stopping: epochs without improvement")
    vtrain.add_argument("--scale", type=float, default=1.0, help="resize the renders by this factor")
    vtrain.add_argument("--seed", type=int, default=0)
    vtrain.add_argument("--init-weights", type=Path, help="a local state dict to start from (e.g. COCO)")
    vtrain.set_defaults(func=cmd_vision_train)
    veval = vsub.add_parser("eval", help="score the segmenters on fresh twin renders against ground truth")
    veval.add_argument("--n", type=int, default=100, help="number of scenes")
    veval.add_argument("--seed", type=int, default=0)
    veval.add_argument("--json", action="store_true", help="print the summary as JSON")
    veval.add_argument("--out", type=Path, help="also write the per-scene rows as CSV")
    veval.add_argument("--config", type=Path, help="TOML file; its [vision] table sets the pipeline")
    veval.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one setting")
    veval.set_defaults(func=cmd_vision_eval)

    demo = sub.add_parser("demo", help="the main job: one twin episode per cultivar, Table III, a rerun recording")
    demo.add_argument("--out", type=Path, default=Path("runs/demo"))
    demo.add_argument("--model", type=Path, help="a trained model directory (default: train one into OUT/model)")
    demo.add_argument("--seed", type=int, default=0)
    _add_episode_options(demo)
    demo.set_defaults(func=cmd_demo)

    run = sub.add_parser("run", help="one episode; writes the result, the MuJoCo states and a recording")
    run.add_argument("--backend", default="sim", help="sim (the twin) or hw (the workcell in --config)")
    _add_emulate_options(run)
    run.add_argument("--cultivar", default="Ajwa")
    run.add_argument("--hydration", default="Normal")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--out", type=Path, required=True)
    run.add_argument("--model", type=Path, help="a trained model directory (default: train one into OUT/model)")
    _add_episode_options(run)
    run.set_defaults(func=cmd_run)

    hw = sub.add_parser("hw", help="the real workcell: probe its devices, or emulate it on the twin")
    hsub = hw.add_subparsers(dest="hw_command", required=True)
    hprobe = hsub.add_parser("probe", help="connect to each named device and print its state as JSON")
    hprobe.add_argument("--robot-host", help="UR controller address (RTDE 30004, dashboard 29999)")
    hprobe.add_argument("--gripper", help="socket://HOST:63352 (URCap) or rtu:///dev/ttyX (Modbus RTU)")
    hprobe.add_argument("--loadcell", help="the load cell's pyserial URL, e.g. /dev/ttyACM0")
    hprobe.set_defaults(func=cmd_hw_probe)
    hemu = hsub.add_parser("emulate", help="serve every device's protocol on the twin until interrupted")
    hemu.add_argument("--dir", type=Path, default=Path("runs/emulator"), help="where hw.toml and the links go")
    hemu.add_argument("--host", default="127.0.0.1", help="address to serve on (any 127.x.y.z works locally)")
    hemu.add_argument("--cultivar", default="Ajwa")
    hemu.add_argument("--hydration", default="Normal")
    hemu.add_argument("--seed", type=int, default=0)
    hemu.add_argument("--config", type=Path, help="TOML file; its [scene] table sets the twin")
    hemu.set_defaults(func=cmd_hw_emulate)

    hand = sub.add_parser("handoff", help="check the twin and the cell agree, then run the episode in the twin")
    hand.add_argument("--config", type=Path, required=True, help="the cell's TOML (hardware and episode sections)")
    hand.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override one setting")
    hand.add_argument("--cultivar", default="Ajwa")
    hand.add_argument("--hydration", default="Normal")
    hand.add_argument("--seed", type=int, default=0)
    hand.add_argument("--out", type=Path, required=True)
    hand.add_argument("--model", type=Path, help="a trained model directory (default: train one into OUT/model)")
    hand.add_argument("--run-hw", action="store_true", help="after the twin passes, run the episode on the cell")
    _add_emulate_options(hand)
    hand.set_defaults(func=cmd_handoff)

    camp = sub.add_parser("campaign", help="a grid of rollouts with domain randomisation; resumable")
    camp.add_argument("--config", type=Path, required=True, help="TOML with a [campaign] table")
    camp.add_argument("--workers", type=int, default=1)
    camp.add_argument("--ray", metavar="local|auto|ADDRESS",
                      help="run on Ray: local starts an instance here, auto joins the running cluster")  # fmt: skip
    camp.add_argument("--out", type=Path, help="run directory (default runs/NAME)")
    camp.add_argument("--limit", type=int, help="stop after this many new rollouts (resume later)")
    camp.set_defaults(func=cmd_campaign)

    report = sub.add_parser("report", help="HTML and markdown report of a run directory")
    report.add_argument("run_dir", type=Path)
    report.set_defaults(func=cmd_report)

    rep = sub.add_parser("replay", help="re-run a recorded episode and check it is bit for bit the same")
    rep.add_argument("run_dir", type=Path)
    rep.set_defaults(func=cmd_replay)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"v2f: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("v2f: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
