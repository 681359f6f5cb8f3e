"""The `v2f` command: it parses and calls, one module per command group. User mistakes print one line
`v2f: error: ...` and exit with status 2; settings the safety envelope refuses, `v2f: refused: ...` and status 3.

Every command runs under one output contract: the paths its parser declares (`options.declare_output`) are checked
before it starts, SIGTERM unwinds it like Ctrl-C (so staged outputs are removed), and an output that cannot be
written (a full device, a read-only file system) is one line, not a traceback."""

from __future__ import annotations

import contextlib
import errno
import os
import sys
import warnings
from collections.abc import Iterator

from v2f.campaign.pool import Terminated, sigterm_interrupts
from v2f.cli.options import OUTPUTS
from v2f.cli.parser import build_parser
from v2f.errors import DeviceUnreachable, InputError, Refusal

# An OSError with one of these while writing is the machine's state, not a bug: it names the path, in one line.
WRITE_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG, errno.EPIPE}


def check_outputs(args) -> None:
    """Refuse, before any work, every declared output path that cannot be written."""
    from v2f.io import check_out

    for dest, option, kind in getattr(args, OUTPUTS, ()):
        value = getattr(args, dest)
        if value is not None:
            check_out(value, kind, option)


@contextlib.contextmanager
def library_warnings(verbose: bool) -> Iterator[None]:
    """Without --verbose, the libraries' warnings stay off stderr, so that a mistake prints exactly one line:
    Python warnings (numpy's overflow and divide by zero on absurd inputs) are ignored, OpenCV logs errors only,
    and V2F_QUIET tells the readers to silence libpng (v2f.io.quiet_stderr)."""
    if verbose:
        yield
        return
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")  # read when cv2 is first imported, after this
    os.environ["V2F_QUIET"] = "1"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            yield
        finally:
            del os.environ["V2F_QUIET"]


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help (0), or argparse's one-line error (2): a status, in-process as well
        return int(exc.code or 0)
    try:
        with sigterm_interrupts(), library_warnings(args.verbose):
            check_outputs(args)
            status = args.func(args)
            if sys.stdout is not None:  # None: started with stdout closed, and print() writes nothing
                sys.stdout.flush()  # a full stdout fails here, inside the contract, not at the interpreter's exit
        return status
    except InputError as exc:
        print(f"v2f: error: {exc}", file=sys.stderr)
        return 2
    except Refusal as exc:
        print(f"v2f: refused: {exc}", file=sys.stderr)
        return 3
    except DeviceUnreachable as exc:
        print(f"v2f: device fault: {exc}", file=sys.stderr)
        return 3
    except OSError as exc:
        if exc.errno not in WRITE_ERRORS:
            raise
        _drop_stdout()
        print(f"v2f: error: {exc.filename or 'output'}: {exc.strerror}", file=sys.stderr)
        return 2
    except Terminated:  # SIGTERM from a scheduler: the campaign's finished rollouts are on disk
        print("v2f: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("v2f: interrupted", file=sys.stderr)
        return 130


def _drop_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's last flush of what could not be written is silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout closed or not a file: nothing left to flush
        pass
