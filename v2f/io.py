"""Atomic output: a file is written beside its target and renamed; a command's run directory is staged beside
`--out` and moved into place when the command succeeds, so a failure leaves neither a half-written file nor a
half-written directory."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import shutil
import sys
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
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes the file private; a plain open() would not
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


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


@contextmanager
def quiet_stderr() -> Iterator[None]:
    """File descriptor 2 on /dev/null within the block while the CLI runs quietly (V2F_QUIET): C libraries such as
    libpng print their warnings there directly, past Python's own warning filters."""
    if not os.environ.get("V2F_QUIET"):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


# Output names: the file system's 255 bytes a name and 4096 a path, less room for the staging name around them.
MAX_NAME_BYTES = 200
MAX_PATH_BYTES = 3800
MAX_TEXT_BYTES = 512 * 2**20  # a text input larger than this is not one of ours (the largest, results.jsonl, ~1 MB)


def read_text(path: Path, what: str = "text") -> str:
    """A UTF-8 text file (a leading byte-order mark dropped); InputError naming the file when it is missing,
    unreadable, too large or not UTF-8."""
    path = Path(path)
    try:
        # A bounded read: a device or a pipe (/dev/zero) reports no size and never ends.
        with path.open("rb") as stream:
            data = stream.read(MAX_TEXT_BYTES + 1)
        if len(data) > MAX_TEXT_BYTES:
            raise InputError(f"{path}: larger than {MAX_TEXT_BYTES // 2**20} MiB, not a {what} file of v2f's")
        return data.decode("utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a {what} file") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text (a {what} file is UTF-8)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None


def read_csv_rows(path: Path, what: str = "CSV") -> list[list[str]]:
    """The rows of a UTF-8 CSV file (a spreadsheet's byte-order mark dropped); InputError naming the file for what
    read_text refuses and for what the csv module cannot parse (a cell past its 131072-character limit, a NUL)."""
    text = read_text(path, what)
    try:
        return list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise InputError(f"{path}: not a readable CSV ({exc})") from None


def read_json(path: Path, what: str = "JSON") -> dict:
    """A JSON file holding one object; InputError naming the file for anything else."""
    text = read_text(path, what)
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        reason = exc.msg if isinstance(exc, json.JSONDecodeError) else "nested too deeply"
        raise InputError(f"{path}: not valid JSON ({reason})") from None
    except ValueError:  # Python's 4300-digit limit on integers
        raise InputError(f"{path}: not valid JSON (a number with too many digits)") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


METADATA = "metadata.json"


def sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _canonical(metadata: dict) -> bytes:
    body = {k: v for k, v in metadata.items() if k != "manifest_sha256"}
    return json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def seal(metadata: dict) -> dict:
    """`metadata` with its manifest: a sha256 over every other field, the files' own digests included."""
    return {**metadata, "manifest_sha256": hashlib.sha256(_canonical(metadata)).hexdigest()}


def _inside(directory: Path, path: Path, what: str) -> None:
    """Refuse a file that resolves (through a link) outside its directory."""
    if not path.resolve().is_relative_to(directory.resolve()):
        raise InputError(f"{path}: points outside the {what} directory")


def read_sealed_dir(
    directory: Path,
    what: str,
    format_: str,
    hint: str,
    expected_files: Callable[[dict], set[str]],
    check: Callable[[dict, Path], None] = lambda metadata, path: None,
) -> dict:
    """The one reader of a sealed directory (a model, a learned policy): its metadata.json inside it, of `format_`,
    checked by `check` (its schema), its manifest intact, its files exactly `expected_files(metadata)`, each inside
    the directory (no link out of it) and matching its checksum. `hint` says how to make a good one."""
    meta_path = directory / METADATA
    if not meta_path.is_file():
        raise InputError(f"{directory}: not a {what} directory (no {METADATA}); {hint}")
    _inside(directory, meta_path, what)
    metadata = read_json(meta_path, f"{what} metadata")
    if metadata.get("format") != format_:
        raise InputError(
            f"{meta_path}: unknown {what} format {metadata.get('format')!r} (expected {format_}); "
            f"one saved by another version of v2f: {hint}"
        )
    check(metadata, meta_path)
    if seal(metadata)["manifest_sha256"] != metadata.get("manifest_sha256"):
        raise InputError(f"{meta_path}: manifest mismatch, the metadata was edited after training")
    expected, files = expected_files(metadata), metadata.get("files")
    if not isinstance(files, dict) or set(files) != expected:
        raise InputError(f"{meta_path}: files must list exactly {', '.join(sorted(expected)) or 'nothing'}")
    for name, digest in files.items():
        path = directory / name
        if not path.is_file():
            raise InputError(f"{path}: missing {what} file")
        _inside(directory, path, what)
        if sha256_file(path) != digest:
            raise InputError(f"{path}: checksum mismatch, the file was changed or truncated")
    return metadata


def atomic_write_json(path: Path, data: Any) -> None:
    atomic_write_text(path, json_text(data, indent=2) + "\n")


def check_out(out: Path, kind: str = "directory", option: str = "--out") -> None:
    """Refuse an output path that cannot be written, before any work: an existing path of the other kind (or not a
    plain file), or a nearest existing ancestor that is a file or not writable."""
    out = Path(out)
    too_long = [part for part in out.parts if len(os.fsencode(part)) > MAX_NAME_BYTES]
    if too_long or len(os.fsencode(str(out.absolute()))) > MAX_PATH_BYTES:
        raise InputError(
            f"{option} {str(out)[:60]}...: a name longer than {MAX_NAME_BYTES} bytes or a path longer than "
            f"{MAX_PATH_BYTES} (the file system's limits, less room for the staging name)"
        )
    if out.exists() and (out.is_dir() if kind == "file" else not out.is_dir()):
        raise InputError(f"{option} {out}: is {'a directory' if out.is_dir() else 'a file'}, expected a {kind}")
    if kind == "file" and out.exists() and not out.is_file():
        raise InputError(f"{option} {out}: is not a regular file")
    ancestor = out.parent if kind == "file" or not out.exists() else out
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"{option} {out}: {ancestor} is a file, not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK) or not _can_create_in(ancestor):
        raise InputError(f"{option} {out}: {ancestor} is not writable")
    if kind == "file" and out.exists() and not os.access(out, os.W_OK):
        raise InputError(f"{option} {out}: is not writable")


def _can_create_in(directory: Path) -> bool:
    """Whether a file can be made in `directory`, tried: permission bits do not tell /proc or a read-only mount."""
    try:
        with tempfile.TemporaryFile(dir=directory):  # unlinked as it is made (O_TMPFILE or an immediate unlink)
            return True
    except OSError:
        return False


@contextmanager
def staged_dir(out: Path) -> Iterator[Path]:
    """A fresh directory to write a command's outputs into; when the block succeeds they are moved into `out`
    together (the directory renamed into place, or its entries moved into an existing `out` after every target was
    checked); when it fails nothing of it remains and `out` is as it was."""
    out = Path(out)
    check_out(out)
    # The stage lies on the file system its outputs go to, so that they are renamed, never copied: inside an `out`
    # that exists (it may be a mount point, a volume), else beside where `out` will be made.
    base = out if out.is_dir() else out.parent
    while not base.exists():
        base = base.parent
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=base))
    os.chmod(stage, 0o777 & ~_umask())  # renamed into place, it must not stay private as mkdtemp makes it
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
