"""The `v2f` argument parser: each command group adds its own subcommands, in the order `v2f --help` lists them."""

from __future__ import annotations

import argparse

from v2f.cli import campaign, dataset, episodes, export, hw, learn, model, sim, vision

COMMANDS = (
    dataset.add_dataset,
    model.add_train,
    model.add_cv,
    model.add_ablate_alpha,
    model.add_predict,
    sim.add_sim,
    vision.add_vision,
    episodes.add_demo,
    episodes.add_run,
    hw.add_hw,
    hw.add_handoff,
    campaign.add_campaign,
    campaign.add_report,
    campaign.add_pick_default,
    episodes.add_replay,
    export.add_export,
    learn.add_train_bc,
)


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's one-line errors: `v2f: error: ...` and status 2, no usage block (--help has it)."""

    def error(self, message: str):
        command = self.prog.removeprefix("v2f").strip()
        self.exit(2, f"v2f: error: {command + ': ' if command else ''}{message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="v2f", description="V2F: vision-to-force grasping of date fruits")
    parser.add_argument(
        "--verbose", action="store_true", help="also show the libraries' warnings (numpy, OpenCV, libpng)"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for add in COMMANDS:
        add(sub)
    return parser
