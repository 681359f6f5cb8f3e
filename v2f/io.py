"""Atomic output: a file is written beside its target and renamed; a command's run directory is staged beside
`--out` and moved into place when the command succeeds, so a failure leaves neither a half-written file nor a
half-written directory."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from v2f.errors import InputError


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Call `write(tmp_path)` on a temporary file in the target's folder, then move it over `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    # mkstemp makes the file private; give it the permissions a plain open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(text))


def json_text(data: Any, indent: int | None = None, sort_keys: bool = False) -> str:
    """JSON that every parser reads: a NaN or an infinity (a check that could not be made, a margin without any
    contact) is written as null, where Python's json would write the non-standard NaN and Infinity."""
    return json.dumps(_finite(data), indent=indent, sort_keys=sort_keys, allow_nan=False)


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def atomic_write_json(path: Path, data: Any) -> None:
    atomic_write_text(path, json_text(data, indent=2) + "\n")


def check_out(out: Path, kind: str = "directory") -> None:
    """Refuse an --out that cannot be written, before any work: an existing path of the other kind, or a nearest
    existing ancestor that is a file or not writable."""
    out = Path(out)
    if out.exists() and out.is_dir() != (kind == "directory"):
        raise InputError(f"--out {out}: is {'a file' if out.is_file() else 'a directory'}, expected a {kind}")
    ancestor = out.parent if kind == "file" or not out.exists() else out
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"--out {out}: {ancestor} is a file, not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"--out {out}: {ancestor} is not writable")


@contextmanager
def staged_dir(out: Path) -> Iterator[Path]:
    """A fresh directory to write a command's outputs into; when the block succeeds they are moved into `out`
    together (the directory renamed into place, or its entries moved into an existing `out` after every target was
    checked); when it fails nothing of it remains and `out` is as it was."""
    out = Path(out)
    check_out(out)
    base = out.parent
    while not base.exists():
        base = base.parent
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=base))
    try:
        yield stage
        _commit(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _commit(stage: Path, out: Path) -> None:
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage, out)
        return
    moves = [(p, out / p.relative_to(stage)) for p in sorted(stage.rglob("*")) if p.is_file()]
    for _, target in moves:  # every clash before the first move, so that a refusal moves nothing
        blocked = next((a for a in [target, *target.parents] if a != out and a.exists()), None)
        if blocked is not None and (blocked.is_dir() if blocked == target else not blocked.is_dir()):
            raise InputError(f"--out {out}: cannot write {target.relative_to(out)} ({blocked} is in the way)")
    for source, target in moves:
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(source, target)
