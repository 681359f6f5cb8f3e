"""Options shared by several commands, one helper each, and the settings they select."""

from __future__ import annotations

import argparse
from pathlib import Path

from v2f.config import MAX_SEED
from v2f.control import DEFAULT_POLICY
from v2f.errors import InputError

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


# Where a command's parser lists the paths it writes, as (dest, option, kind): `v2f` checks each one before the
# command starts (v2f.cli.main), and tests/test_cli_contract.py finds every command's outputs here.
OUTPUTS = "outputs_"


def declare_output(p: argparse.ArgumentParser, dest: str, option: str, kind: str) -> None:
    """Record that the command writes the path in `dest` (a "file" or a "directory")."""
    p.set_defaults(**{OUTPUTS: (*(p.get_default(OUTPUTS) or ()), (dest, option, kind))})


def add_out(
    p: argparse.ArgumentParser,
    help: str | None = None,
    required: bool = True,
    default: Path | None = None,
    kind: str = "directory",
    option: str = "--out",
) -> None:
    action = p.add_argument(option, type=Path, required=required, default=default, help=help)
    declare_output(p, action.dest, option, kind)


def number(kind: type, low: float, high: float, low_open: bool = False):
    """An argparse type: a finite `kind` in [low, high] (low excluded when `low_open`), else argparse's one-line
    error. Every numeric option uses one (tests/test_cli_contract.py checks)."""
    from v2f.config import ranged

    def parse(text: str):
        try:
            return ranged("", text, kind, low, high, low_open)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix(": ")) from None

    parse.bounds = (kind, low, high, low_open)  # type: ignore[attr-defined]
    return parse


# A --seed: numpy's seed sequences take no negative entropy.
seed = number(int, 0, MAX_SEED)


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
    f"{DEFAULT_POLICY} (default), v2f, v2f-paper (with --model of a paper-faithful model), v2f-least, v2f-refine, v2f-probe, "
    "fixed:<N>, oracle (sim), learned:DIR (v2f train-bc); a v2f policy may end in :p<P>, the percentile of its lower "
    "bound (e.g. v2f-least:p20); any may end in +fast (the cell's motion limits, transport per fruit)"
)


def add_policy(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", default=DEFAULT_POLICY, help=POLICY_HELP)
