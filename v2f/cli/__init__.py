"""The `v2f` command: it parses and calls, one module per command group. User mistakes print one line
`v2f: error: ...` and exit with status 2; settings the safety envelope refuses, `v2f: refused: ...` and status 3."""

from __future__ import annotations

import sys

from v2f.campaign.pool import Terminated
from v2f.cli.parser import build_parser
from v2f.errors import InputError, Refusal


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"v2f: error: {exc}", file=sys.stderr)
        return 2
    except Refusal as exc:
        print(f"v2f: refused: {exc}", file=sys.stderr)
        return 3
    except Terminated:  # SIGTERM from a scheduler: the campaign's finished rollouts are on disk
        print("v2f: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("v2f: interrupted", file=sys.stderr)
        return 130
