"""`v2f export`: recorded episodes in other tools' formats."""

from __future__ import annotations

import argparse
from pathlib import Path

from v2f.cli.options import add_out


def add_export(sub) -> None:
    export = sub.add_parser("export", help="recorded episodes as a dataset for other tools (LeRobot)")
    esub = export.add_subparsers(dest="export_command", required=True)
    lerobot = esub.add_parser("lerobot", help="run directories with recordings as one LeRobotDataset v3.0")
    lerobot.add_argument(
        "run_dirs",
        type=Path,
        nargs="+",
        metavar="RUN_DIR",
        help="run directories of v2f run, or campaign directories recorded with recordings = true",
    )
    add_out(lerobot, "dataset directory (load it with LeRobotDataset(repo_id, root=DIR))")
    lerobot.set_defaults(func=cmd_export_lerobot)


def cmd_export_lerobot(args: argparse.Namespace) -> int:
    from v2f.control.lerobot_export import export_lerobot

    info = export_lerobot(args.run_dirs, args.out)
    left_out = info["v2f_left_out"]
    print(
        f"wrote {args.out}: {info['total_episodes']} episodes, {info['total_frames']} frames at {info['fps']} fps "
        f"(meta/, data/, videos/)" + (f"; {left_out} run directories recorded nothing (refused)" if left_out else "")
    )
    return 0
