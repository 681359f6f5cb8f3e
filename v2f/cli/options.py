"""Options shared by several commands, one helper each, and the settings they select."""

from __future__ import annotations

import argparse
from pathlib import Path

from v2f.control import DEFAULT_POLICY

DEFAULT_MODEL_HELP = "a trained model directory (default: train one into OUT/model)"


def add_config(p: argparse.ArgumentParser, help: str, required: bool = False) -> None:
    p.add_argument("--config", type=Path, required=required, help=help)


def add_set(p: argparse.ArgumentParser, help: str, metavar: str = "KEY=VALUE") -> None:
    p.add_argument("--set", action="append", default=[], metavar=metavar, help=help)


def add_table_options(p: argparse.ArgumentParser, table: str, sets: str) -> None:
    """--config and --set for a command whose settings are one TOML table."""
    add_config(p, f"TOML file; its [{table}] table sets {sets}")
    add_set(p, f"override one [{table}] setting")


def add_episode_options(p: argparse.ArgumentParser) -> None:
    add_config(p, "TOML file with [scene], [vision], [envelope], [controller] tables")
    add_set(p, "override one setting, e.g. envelope.safety_factor=0.8", metavar="SECTION.KEY=VALUE")


def add_out(
    p: argparse.ArgumentParser, help: str | None = None, required: bool = True, default: Path | None = None
) -> None:
    p.add_argument("--out", type=Path, required=required, default=default, help=help)


def seed(text: str) -> int:
    """A --seed: a whole number >= 0 (numpy's seed sequences take no negative entropy)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {value}")
    return value


def add_seed(p: argparse.ArgumentParser, help: str | None = None, default: int | None = 0) -> None:
    p.add_argument("--seed", type=seed, default=default, help=help)


def add_model(p: argparse.ArgumentParser, help: str | None = DEFAULT_MODEL_HELP, required: bool = False) -> None:
    p.add_argument("--model", type=Path, required=required, help=help)


def add_quiet(p: argparse.ArgumentParser, help: str | None = None) -> None:
    p.add_argument("--quiet", action="store_true", help=help)


def add_fruit(p: argparse.ArgumentParser) -> None:
    """--cultivar and --hydration of the fruit on the table, the paper's reference fruit by default."""
    p.add_argument("--cultivar", default="Ajwa")
    p.add_argument("--hydration", default="Normal")


def add_emulate_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--emulate",
        action="store_true",
        help="hw backend dry run: start the twin-backed emulators of every device first",
    )
    p.add_argument("--emulator-host", default="127.0.0.1", help="address the emulators serve on")


def config_source(args: argparse.Namespace) -> str:
    """How error messages name the settings' origin: the --config file, else the defaults."""
    return str(args.config) if args.config else "config"


def table_config(cls, args: argparse.Namespace, table: str):
    """`cls` from the defaults, the --config file's `[table]` and the --set overrides."""
    from v2f.config import build_config, read_toml_table

    return build_config(cls, read_toml_table(args.config, table), args.set, config_source(args))


def out_dir(path: Path) -> Path:
    """The --out run directory, created."""
    path.mkdir(parents=True, exist_ok=True)
    return path


POLICY_HELP = (
    f"{DEFAULT_POLICY} (default), v2f, v2f-paper (with --model of a paper-faithful model), v2f-least, v2f-refine, "
    "fixed:<N>, oracle (sim), learned:DIR (v2f train-bc); a v2f policy may end in :p<P>, the percentile of its lower "
    "bound (e.g. v2f-least:p20); any may end in +fast (the cell's motion limits, transport per fruit)"
)


def add_policy(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", default=DEFAULT_POLICY, help=POLICY_HELP)
