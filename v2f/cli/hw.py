"""`v2f hw` (probe the workcell's devices, or emulate them on the twin) and `v2f handoff` (twin and cell agree)."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from v2f.cli.options import (
    add_config,
    add_emulate_options,
    add_fruit,
    add_model,
    add_out,
    add_policy,
    add_seed,
    add_set,
)
from v2f.errors import InputError
from v2f.io import json_text


def add_hw(sub) -> None:
    hw = sub.add_parser("hw", help="the real workcell: probe its devices, or emulate it on the twin")
    hsub = hw.add_subparsers(dest="hw_command", required=True)
    hprobe = hsub.add_parser("probe", help="connect to each named device and print its state as JSON")
    hprobe.add_argument("--robot-host", help="UR controller address (RTDE 30004, dashboard 29999)")
    hprobe.add_argument("--gripper", help="socket://HOST:63352 (URCap) or rtu:///dev/ttyX (Modbus RTU)")
    hprobe.add_argument("--loadcell", help="the load cell's pyserial URL, e.g. /dev/ttyACM0")
    hprobe.set_defaults(func=cmd_hw_probe)
    hemu = hsub.add_parser("emulate", help="serve every device's protocol on the twin until interrupted")
    add_out(hemu, "where hw.toml and the links go", required=False, default=Path("runs/emulator"), option="--dir")
    hemu.add_argument("--host", default="127.0.0.1", help="address to serve on (any 127.x.y.z works locally)")
    add_fruit(hemu)
    add_seed(hemu)
    add_config(hemu, "TOML file; its [scene] table sets the twin")
    hemu.set_defaults(func=cmd_hw_emulate)


def add_handoff(sub) -> None:
    hand = sub.add_parser("handoff", help="check the twin and the cell agree, then run the episode in the twin")
    add_config(hand, "the cell's TOML (hardware and episode sections)", required=True)
    add_set(hand, "override one setting", metavar="SECTION.KEY=VALUE")
    add_fruit(hand)
    add_seed(hand)
    add_out(hand)
    add_model(hand)
    add_policy(hand)
    hand.add_argument("--run-hw", action="store_true", help="after the twin passes, run the episode on the cell")
    add_emulate_options(hand)
    hand.set_defaults(func=cmd_handoff)


def check_cell_config(cell_config: Path | None, hw_overrides: list[str], emulate: bool) -> None:
    """Every device address stated, before a model is trained or a device is reached."""
    from v2f.hw.config import load_hw_config

    if cell_config is None and not emulate:
        raise InputError("--backend hw: give the cell's --config (see hw/example.toml), or --emulate for a dry run")
    if cell_config is not None:
        load_hw_config(cell_config, hw_overrides)


def run_hw(
    args: argparse.Namespace,
    episode,
    out: Path,
    loaded: tuple,
    model_dir: Path,
    hw_overrides: list[str],
    policy,
    record: bool = True,
) -> tuple[int, dict]:
    """The episode on the cell of `--config` (or on emulators with `--emulate`) with the `loaded` (model, metadata);
    writes `out`/result.json (the caller stages `out`); (0 when the fruit was placed and the re-scan saw it there,
    the result)."""
    from v2f.control.cell import run_cell_episode
    from v2f.control.hw_episode import HW_RESULT_FORMAT

    model, metadata = loaded
    result = run_cell_episode(
        episode,
        model,
        metadata,
        args.config,
        hw_overrides,
        args.emulate,
        out / "emulator",
        args.emulator_host,
        policy,
        out if record else None,
    )
    result["model"] = str(model_dir)
    HW_RESULT_FORMAT.write(out / HW_RESULT_FORMAT.file, result)
    log = result["log"]
    print(
        json_text(
            {
                "backend": "hw",
                "outcome": log["outcome"],
                "reason": log["reason"],
                "hold_force_N": round(log["hold_force_n"], 4),
                "seen_on_place_stand": result["checks"].get("seen_on_place_stand"),
                "safety_trips": len(result["safety"]),
            }
        )
    )
    return (0 if result["checks"]["success"] else 1), result


def cmd_hw_probe(args: argparse.Namespace) -> int:
    from v2f.hw.backend import probe

    if not (args.robot_host or args.gripper or args.loadcell):
        raise InputError("hw probe: name at least one device (--robot-host, --gripper, --loadcell)")
    report, failures = probe(args.robot_host, args.gripper, args.loadcell)
    print(json_text(report, indent=2))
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
    print(
        json.dumps(
            {
                "ready": True,
                "host": args.host,
                "config": str(workcell.config.source),
                "loadcell": workcell.loadcell.url,
                "gripper_rtu": workcell.modbus.url,
            }
        ),
        flush=True,
    )
    with contextlib.suppress(KeyboardInterrupt):
        workcell.run(stop)
    return 0


def cmd_handoff(args: argparse.Namespace) -> int:
    from v2f.control.episode import run_episode
    from v2f.control.handoff import cell_report, twin_report
    from v2f.control.hw_episode import handoff_checks
    from v2f.control.policy import resolve_policy
    from v2f.control.runs import episode_config, load_or_train, save_run
    from v2f.hw.config import load_hw_config, split_overrides
    from v2f.io import atomic_write_json, staged_dir

    policy = resolve_policy(args.policy)
    if policy.needs_truth:
        raise InputError("--policy oracle: needs the twin's truth; the cell has none to agree with")
    hw_overrides, episode_overrides = split_overrides(args.set)
    hw = load_hw_config(args.config, hw_overrides)
    config = episode_config(args.cultivar, args.hydration, args.seed, args.config, episode_overrides)
    rows = handoff_checks(hw, config)
    for row in rows:
        print(
            f"{'ok  ' if row['ok'] else 'FAIL'}  {row['check']}: twin {row['twin']}, cell {row['cell']}"
            + (f"  ({row['note']})" if not row["ok"] and row["note"] else "")
        )
    report = {"checks": rows, "twin": None, "hw": None}
    if not all(r["ok"] for r in rows):  # a verdict, not a mistake: the report says which checks failed
        with staged_dir(args.out) as stage:
            atomic_write_json(stage / "handoff.json", report)
        print(f"wrote {args.out / 'handoff.json'}: the twin and the cell disagree (the FAIL lines above)")
        return 1
    loaded, model_dir = load_or_train(args.model, args.out)
    with staged_dir(args.out) as stage:
        twin = run_episode(config, *loaded, policy=policy)
        save_run(twin, model_dir, stage / "twin")
        report["twin"] = twin_report(twin)
        print(f"twin: {json_text(report['twin'])}")
        ok = twin.checks.success
        if ok and args.run_hw:
            status, result = run_hw(args, config, stage / "hw", loaded, model_dir, hw_overrides, policy)
            report["hw"] = cell_report(result["log"], twin)
            print(f"cell: {json_text(report['hw'])}")
            ok = status == 0 and report["hw"]["agrees_with_twin"]
        atomic_write_json(stage / "handoff.json", report)
    print(f"wrote {args.out / 'handoff.json'}")
    return 0 if ok else 1
