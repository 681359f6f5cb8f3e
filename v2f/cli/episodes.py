"""`v2f demo`, `run` and `replay`: grasp episodes in the twin (or on the cell), and their bit-for-bit replay."""

from __future__ import annotations

import argparse
from pathlib import Path

from v2f.cli.hw import check_cell_config, run_hw
from v2f.cli.options import (
    add_emulate_options,
    add_episode_options,
    add_fruit,
    add_model,
    add_out,
    add_policy,
    add_seed,
)
from v2f.errors import InputError
from v2f.io import json_text, staged_dir


def add_demo(sub) -> None:
    demo = sub.add_parser("demo", help="the main job: one twin episode per cultivar, Table III, a rerun recording")
    add_out(demo, required=False, default=Path("runs/demo"))
    add_model(demo)
    add_seed(demo)
    add_episode_options(demo)
    demo.set_defaults(func=cmd_demo)


def add_run(sub) -> None:
    run = sub.add_parser("run", help="one episode; writes the result, the MuJoCo states and a recording")
    run.add_argument("--backend", default="sim", help="sim (the twin) or hw (the workcell in --config)")
    add_emulate_options(run)
    add_fruit(run)
    add_seed(run)
    add_out(run)
    add_model(run)
    add_episode_options(run)
    add_policy(run)
    run.add_argument(
        "--no-record",
        action="store_true",
        help="skip the episode's recording (recording.npz/json: observations and commands at 25 Hz, for datasets)",
    )
    run.set_defaults(func=cmd_run)


def add_replay(sub) -> None:
    rep = sub.add_parser("replay", help="re-run a recorded episode and check it is bit for bit the same")
    rep.add_argument("run_dir", type=Path)
    rep.set_defaults(func=cmd_replay)


def cmd_demo(args: argparse.Namespace) -> int:
    """The paper's experiment in the twin: one episode per cultivar at Normal hydration, Table III, a recording."""
    from v2f.control.episode import run_episode
    from v2f.control.runs import episode_config, load_or_train, table3_csv
    from v2f.io import atomic_write_json, atomic_write_text
    from v2f.plots import plot_force_traces
    from v2f.viz.rerun_log import write_recording

    out = args.out
    configs = {c: episode_config(c, "Normal", args.seed, args.config, args.set) for c in ("Ajwa", "Barhi", "Sagai")}
    (model, metadata), model_dir = load_or_train(args.model, out)
    results, rows = {}, []
    with staged_dir(out) as stage:
        for cultivar, config in configs.items():
            result = run_episode(config, model, metadata)
            results[cultivar] = result
            rows.append(result.table_row())
            atomic_write_json(stage / "episodes" / f"{cultivar}.json", result.to_json())
            print(f"{cultivar}: {result.log.outcome}" + (f" ({result.log.reason})" if result.log.reason else ""))
        atomic_write_text(stage / "table3.csv", table3_csv(rows))
        write_recording(stage / "demo.rrd", results)
        plot_force_traces(results, stage / "force_traces.png")
    print("Table III (twin analogue):")
    print(table3_csv(rows), end="")
    print(
        f"wrote {out}: table3.csv, episodes/*.json, force_traces.png, demo.rrd (open with: rerun "
        f"{out / 'demo.rrd'}), {model_dir}"
    )
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from v2f.control.episode import run_episode
    from v2f.control.learned import check_policies
    from v2f.control.policy import resolve_policy
    from v2f.control.recorder import RecorderConfig
    from v2f.control.runs import episode_config, load_or_train, save_run
    from v2f.hw.config import split_overrides

    if args.backend not in ("sim", "hw"):
        raise InputError(f"--backend {args.backend}: expected sim (the twin) or hw (the workcell, or its emulators)")
    hw_overrides, episode_overrides = split_overrides(args.set)
    config = episode_config(args.cultivar, args.hydration, args.seed, args.config, episode_overrides)
    policy = resolve_policy(args.policy)
    check_policies([policy])
    if policy.model == "paper" and args.model is None:
        raise InputError("--policy v2f-paper: give --model DIR of a paper-faithful model (v2f train --kind paper)")
    if args.backend == "hw":
        if policy.needs_truth:  # before any device or emulator starts
            raise InputError("--policy oracle: needs the twin's truth; the hardware backend has none")
        check_cell_config(args.config, hw_overrides, args.emulate)
        loaded, model_dir = load_or_train(args.model, args.out)
        with staged_dir(args.out) as stage:
            status, _ = run_hw(args, config, stage, loaded, model_dir, hw_overrides, policy, not args.no_record)
        print(f"wrote {args.out / 'result.json'}")
        return status
    if hw_overrides or args.emulate:
        raise InputError("--backend sim: hardware settings and --emulate belong to --backend hw")
    out = args.out
    (model, metadata), model_dir = load_or_train(args.model, out)
    with staged_dir(out) as stage:
        record = None if args.no_record else RecorderConfig()
        result = run_episode(config, model, metadata, policy=policy, record=record)
        save_run(result, model_dir, stage)
    print(json_text(result.table_row()))
    recording = "" if args.no_record else ", recording.npz/json"
    print(f"wrote {out}: run.json, result.json, states.npz, episode.rrd{recording}")
    return 0 if result.checks.success else 1


def cmd_replay(args: argparse.Namespace) -> int:
    from v2f.control.runs import replay

    identical, message = replay(args.run_dir)
    print(message)
    return 0 if identical else 1
