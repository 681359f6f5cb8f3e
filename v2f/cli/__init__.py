"""The `v2f` command: it parses and calls, one module per command group. User mistakes print one line
`v2f: error: ...` and exit with status 2."""

from __future__ import annotations

import sys

from v2f.cli.parser import build_parser
from v2f.errors import InputError


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"v2f: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("v2f: interrupted", file=sys.stderr)
        return 130
