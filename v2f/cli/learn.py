"""`v2f train-bc`: a behaviour-cloning policy from LeRobot datasets of recorded episodes."""

from __future__ import annotations

import argparse
from pathlib import Path

from v2f.cli.options import add_out, add_quiet, add_seed, number


def add_train_bc(sub) -> None:
    bc = sub.add_parser(
        "train-bc", help="a behaviour-cloning policy from exported episodes; run it with --policy learned:DIR"
    )
    bc.add_argument("datasets", type=Path, nargs="+", metavar="DATASET", help="LeRobot datasets of v2f export lerobot")
    bc.add_argument("--epochs", type=number(int, 1, 10**6), default=2000, help="full-batch passes over the keyframes")
    bc.add_argument("--hidden", type=number(int, 1, 4096), default=128, help="units per hidden layer")
    bc.add_argument("--layers", type=number(int, 1, 16), default=2, help="hidden layers")
    bc.add_argument(
        "--lr", type=number(float, 0, 1, low_open=True), default=3e-3, help="Adam's learning rate (cosine-annealed)"
    )
    add_seed(bc, "the initial weights' and the batches' seed")
    add_out(bc, "policy directory: metadata.json, policy.safetensors")
    add_quiet(bc, "no progress bar")
    bc.set_defaults(func=cmd_train_bc)


def cmd_train_bc(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from v2f.control.learned import BCConfig, read_demonstrations, train_bc

    config = BCConfig(args.hidden, args.layers, args.epochs, learning_rate=args.lr, seed=args.seed)
    demos = read_demonstrations(args.datasets)  # before the progress bar: a bad dataset is one line
    with tqdm(total=config.epochs, desc="train-bc", disable=args.quiet) as bar:
        meta = train_bc(demos, args.out, config, progress=bar.update)
    t = meta["training"]
    print(
        f"wrote {args.out}: {t['episodes']} episodes, {t['steps']} keyframes; on them {t['kinds_right']:.1%} of "
        f"the steps right, waypoints within {t['worst_waypoint_error_m'] * 1e3:.1f} mm"
    )
    return 0
