"""`replay` reads a run directory against its schema: a run.json or result.json of the wrong shape is refused in
one line (exit 2) before anything runs, not trusted into a traceback or a replay of another seed."""

from __future__ import annotations

import json
import shutil

import pytest

from v2f.cli import main


@pytest.fixture(scope="module")
def run_dir(small_model_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "ajwa"
    command = ["run", "--backend", "sim", "--policy", "fixed:0.3", "--cultivar", "Ajwa", "--seed", "2", "--no-record"]
    assert main([*command, "--model", str(small_model_dir), "--out", str(out)]) == 0
    return out


def _edit(path, change) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


CASES = {
    "result.json is {}": ("result.json", lambda d: d.clear()),
    "result.json log is a list": ("result.json", lambda d: d.update(log=[])),
    "policy is 5": ("run.json", lambda d: d.update(policy=5)),
    "policy is null": ("run.json", lambda d: d.update(policy=None)),
    "model is missing": ("run.json", lambda d: d.pop("model")),
    "the episode is a list": ("run.json", lambda d: d.update(episode=[])),
    "the scene is a list": ("run.json", lambda d: d["episode"].update(scene=[1, 2])),
    "seed 1.5": ("run.json", lambda d: d["episode"].update(seed=1.5)),
    "seed true": ("run.json", lambda d: d["episode"].update(seed=True)),
    "seed -1": ("run.json", lambda d: d["episode"].update(seed=-1)),
    "an unknown scene key": ("run.json", lambda d: d["episode"]["scene"].update(colour="red")),
    "a cultivar of 3": ("run.json", lambda d: d["episode"].update(cultivar=3)),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_wrong_shaped_run_directory_is_refused_in_one_line(run_dir, tmp_path, capsys, case):
    name, change = CASES[case]
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    _edit(copy / name, change)
    capsys.readouterr()
    assert main(["replay", str(copy)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("v2f: error: ") and error.count("\n") == 1, error
