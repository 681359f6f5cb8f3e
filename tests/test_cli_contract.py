"""The output and option contract of every `v2f` command, found from the parser itself, so that a command added
without it fails here: every path it writes is declared and refused before any work when it cannot be written,
every numeric option is ranged, SIGTERM and a full device leave one line and nothing behind."""

from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from v2f.cli import main
from v2f.cli.options import OUTPUTS
from v2f.cli.parser import build_parser

ROOT = Path(__file__).resolve().parents[1]
# The commands that write nothing but stdout (and `hw probe`'s devices): every other command declares its outputs.
PRINTS_ONLY = {"dataset validate", "dataset describe", "predict", "vision measure", "hw probe", "replay"}
OUTPUT_NAMES = {"out", "save_csv", "dir", "json_out"}


@pytest.fixture(scope="module")
def dataset_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "lab.csv"
    assert main(["dataset", "make", "--n", "90", "--seed", "4", "--out", str(path), "--quiet"]) == 0
    return path


def leaves(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    """(command words, its parser) for every runnable command."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from leaves(sub, (*prefix, name))
            return
    yield " ".join(prefix), parser


COMMANDS = dict(leaves(build_parser()))


def declared(parser: argparse.ArgumentParser) -> tuple:
    return parser.get_default(OUTPUTS) or ()


def argv_for(command: str, parser: argparse.ArgumentParser, missing: Path, **given: str) -> list[str]:
    """The command with every required argument given a path that does not exist (the command fails at its first
    read), and the `given` options."""
    argv = command.split()
    for action in parser._actions:
        if action.dest in given or action.dest == "help":
            continue
        if not action.option_strings:
            argv.append(str(missing))
        elif action.required:
            argv += [action.option_strings[0], str(missing)]
    for dest, value in given.items():  # OPTION=VALUE, so that a value such as -1 is the option's own
        action = next(a for a in parser._actions if a.dest == dest)
        argv += [value] if not action.option_strings else [f"{action.option_strings[0]}={value}"]
    return argv


def tree(path: Path) -> set[str]:
    return {str(p.relative_to(path)) for p in path.rglob("*")}


def run(argv: list[str], capsys) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().err


def test_the_parser_lists_every_command():
    assert len(COMMANDS) >= 24 and "campaign" in COMMANDS and "sim rollout" in COMMANDS


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_declares_what_it_writes(command):
    parser = COMMANDS[command]
    outputs = {dest for dest, _, _ in declared(parser)}
    undeclared = {a.dest for a in parser._actions if a.dest in OUTPUT_NAMES} - outputs
    assert not undeclared, f"{command}: output options {undeclared} bypass the output contract (use add_out)"
    assert outputs or command in PRINTS_ONLY, f"{command}: writes nothing? declare its outputs or list it here"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_numeric_option_is_ranged(command):
    for action in COMMANDS[command]._actions:
        assert action.type not in (int, float), f"{command} {action.option_strings}: use options.number(...)"
        if action.type is not None and action.type is not Path and action.type is not str:
            assert hasattr(action.type, "bounds"), f"{command} {action.option_strings}: an unchecked type"


OUTPUT_CASES = [(command, dest, kind) for command, p in sorted(COMMANDS.items()) for dest, _, kind in declared(p)]


@pytest.mark.parametrize(("command", "dest", "kind"), OUTPUT_CASES)
@pytest.mark.parametrize("blocker", ["below a file", "the other kind"])
def test_an_output_that_cannot_be_written_is_refused_before_any_work(tmp_path, capsys, command, dest, kind, blocker):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    (tmp_path / "a_dir").mkdir()
    bad = a_file / "out" if blocker == "below a file" else tmp_path / ("a_dir" if kind == "file" else "a_file")
    before = tree(tmp_path)
    code, err = run(argv_for(command, COMMANDS[command], tmp_path / "missing", **{dest: str(bad)}), capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith("v2f: error: ") and str(bad) in err, err
    assert tree(tmp_path) == before


def main_as_a_user(argv: list[str]) -> tuple[int, str]:
    """`main(argv)` in a forked child that is not root (root writes anywhere), with its stderr."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: nobody, who may not even read the interpreter's home; everything it needs is loaded
        code = 99
        try:
            os.close(read_end)
            sys.stderr = os.fdopen(write_end, "w")
            if os.geteuid() == 0:
                os.setgid(65534)
                os.setuid(65534)
            code = main(argv)
            sys.stderr.flush()
        finally:
            os._exit(code)
    os.close(write_end)
    with os.fdopen(read_end) as pipe:
        err = pipe.read()
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]), err


@pytest.mark.skipif(os.name != "posix", reason="POSIX permissions")
@pytest.mark.parametrize(
    ("command", "dest"), [("dataset make", "out"), ("cv", "out"), ("dataset plot-curve", "save_csv")]
)
def test_a_read_only_directory_is_refused(command, dest):
    # Not under pytest's tmp_path, which only its owner may enter.
    tmp_path = Path(tempfile.mkdtemp(prefix="v2f-read-only-"))
    tmp_path.chmod(0o755)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    code, err = main_as_a_user(
        argv_for(command, COMMANDS[command], tmp_path / "missing", **{dest: str(locked / "new")})
    )
    assert code == 2 and err.count("\n") == 1 and "not writable" in err, err
    assert list(locked.iterdir()) == []
    shutil.rmtree(tmp_path)


def test_a_full_stdout_is_one_line(tmp_path, dataset_csv):
    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [sys.executable, "-m", "v2f.cli", "dataset", "describe", str(dataset_csv), "--json"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            timeout=120,
        )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "No space left" in proc.stderr, proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize("command", ["cv", "sim rollout"])
def test_sigterm_leaves_nothing_behind(tmp_path, dataset_csv, command):
    out = tmp_path / "out"
    extra = ["--data", str(dataset_csv), "--quiet"] if command == "cv" else ["--episodes", "5"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "v2f.cli", *command.split(), "--out", str(out), *extra],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    deadline = time.monotonic() + 300

    def stages() -> list[Path]:  # the staged run directory: beside --out, or inside it once it exists (its model)
        return [p for d in (tmp_path, out) if d.is_dir() for p in d.iterdir() if p.name.startswith(".out.")]

    while not stages():
        assert proc.poll() is None and time.monotonic() < deadline, "the command never staged its output"
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and err.strip().splitlines()[-1] == "v2f: terminated", err
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "out") == [], list(tmp_path.iterdir())
    assert stages() == []
    assert not out.exists() or not any(out.iterdir()) or (out / "model").is_dir()


NUMBERS = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "-1", "0", "-0", "1e308", "1e9", str(10**30), "1.5", "x", ""]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**12), 10**12).map(str),
)
NUMERIC = [
    (command, action.dest)
    for command, p in sorted(COMMANDS.items())
    for action in p._actions
    if hasattr(action.type, "bounds")
]


@pytest.mark.parametrize(("command", "dest"), NUMERIC)
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=NUMBERS)
def test_numeric_options_take_a_value_in_range_or_refuse_it_in_one_line(capsys, command, dest, text):
    parser = COMMANDS[command]
    action = next(a for a in parser._actions if a.dest == dest)
    kind, low, high, low_open = action.type.bounds
    argv = argv_for(command, parser, Path("/nonexistent"), **{dest: text})
    try:
        value = float(text)
    except (ValueError, OverflowError):
        value = math.nan
    in_range = math.isfinite(value) and (low < value if low_open else low <= value) and value <= high
    if in_range and (kind is float or value == int(value)):
        assert getattr(build_parser().parse_args(argv), dest) == kind(value)
        return
    capsys.readouterr()  # what earlier examples printed
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and action.option_strings[0] in err, (text, err)


def input_paths(parser: argparse.ArgumentParser) -> list[str]:
    """The dests of a command's path arguments that it reads (every Path that is not a declared output)."""
    outputs = {dest for dest, _, _ in declared(parser)}
    return [a.dest for a in parser._actions if a.type is Path and a.dest not in outputs]


INPUT_CASES = [(command, dest) for command, p in sorted(COMMANDS.items()) for dest in input_paths(p)]


def test_every_command_that_reads_a_file_is_listed():
    assert len(INPUT_CASES) >= 30, INPUT_CASES


@pytest.mark.parametrize(("command", "dest"), INPUT_CASES)
@pytest.mark.parametrize("kind", ["a directory", "not UTF-8", "unreadable"])
def test_an_input_that_cannot_be_read_is_one_line(tmp_path, capsys, command, dest, kind):
    """Every path a command reads goes through a reader that names the file: a directory where a file belongs, a
    file of binary junk, or one its user may not read give one line and exit 2, never a traceback."""
    junk = tmp_path / "junk"
    if kind == "a directory":
        junk.mkdir()
        (junk / "metadata.json").write_bytes(b"\xff\xfe\x00junk")  # a model or run directory that is junk too
    else:
        junk.write_bytes(b"\xff\xfe\x00\x9cjunk\n" * 64)
    parser = COMMANDS[command]
    outputs = {d: str(tmp_path / "out" / d) for d, _, _ in declared(parser)}
    argv = argv_for(command, parser, tmp_path / "missing", **outputs, **{dest: str(junk)})
    if kind == "unreadable":
        junk.chmod(0o000)
        code, err = main_as_a_user(argv)
    else:
        code, err = run(argv, capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith("v2f: error: ") and "Traceback" not in err, err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*"))
