"""Every file the commands write has one declared format (`v2f.schema.Format`), and its readers refuse what does not
fit it. Generic over the formats: the files come from real commands (a run with a recording, a campaign, a LeRobot
export, a trained policy); a JSON file that no format declares fails the first test; each format's schema is walked
to mutate every field it types (a foreign value, a NaN, a missing key), and each mutation must be refused in one
line; and each command that reads a format refuses a mutated file with exit 2, one line, nothing written."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from v2f.cli import main
from v2f.errors import InputError
from v2f.schema import FORMATS, Format, json_value, mapping, nullable, optional

pytestmark = pytest.mark.slow  # episodes, a campaign, an export and a training
FOREIGN = {"v2f-foreign": [1]}  # an object where a field's schema wants something else


@pytest.fixture(scope="module")
def written(small_model_dir, tmp_path_factory):
    """Directories as the commands write them, with the paths of their JSON files."""
    root = tmp_path_factory.mktemp("formats")
    model = ["--model", str(small_model_dir)]
    run = root / "run"
    assert main(["run", "--backend", "sim", "--cultivar", "Ajwa", "--seed", "3", *model, "--out", str(run)]) == 0
    assert main(["export", "lerobot", str(run), "--out", str(root / "data")]) == 0
    bc = ["train-bc", str(root / "data"), "--epochs", "20", "--out", str(root / "policy"), "--quiet"]
    assert main(bc) == 0
    (root / "campaign.toml").write_text(
        '[campaign]\nname = "formats"\nseed = 5\ncultivars = ["Barhi"]\nhydrations = ["Normal"]\n'
        'fruits_per_cell = 1\npolicies = ["fixed:0.4"]\nsafety_factors = [0.8]\nrecordings = true\n'
    )
    campaign = root / "campaign"
    shutil.copytree(small_model_dir, campaign / "model")
    assert main(["campaign", "--config", str(root / "campaign.toml"), "--workers", "1", "--out", str(campaign)]) == 0
    files = sorted(p for p in root.rglob("*") if p.suffix in (".json", ".jsonl") and p.is_file())
    return root, files


def _documents(path: Path) -> list:
    text = path.read_text()
    return [json.loads(line) for line in text.splitlines()] if path.suffix == ".jsonl" else [json.loads(text)]


def _fitting(path: Path) -> Format:
    """The one declared format that `path` (as written) fits."""
    candidates = [f for f in FORMATS.values() if f.file == path.name]
    assert candidates, f"{path.name}: a file the commands write has no declared format"
    fitting = []
    for candidate in candidates:
        try:
            for document in _documents(path):
                candidate.validate(document, str(path))
        except InputError:
            continue
        fitting.append(candidate)
    assert len(fitting) == 1, f"{path}: fits {len(fitting)} of the formats named {path.name}"
    return fitting[0]


def test_every_json_file_the_commands_write_fits_one_declared_format(written):
    _, files = written
    names = {p.name for p in files}
    assert {"run.json", "result.json", "recording.json", "info.json", "metadata.json", "campaign.json"} <= names
    assert "results.jsonl" in names
    for path in files:
        _fitting(path)


def _fields(schema, value, path=()):
    """(path, field schema, required) for every field the schema types in `value`, walking both together."""
    if isinstance(schema, nullable):
        if value is not None:
            yield from _fields(schema.schema, value, path)
        return
    if isinstance(schema, dict) and isinstance(value, dict):
        for key, sub in schema.items():
            inner = sub.schema if isinstance(sub, optional) else sub
            if key in value:
                yield (*path, key), inner, not isinstance(sub, optional)
                yield from _fields(inner, value[key], (*path, key))
    elif isinstance(schema, mapping) and isinstance(value, dict) and schema.values is not json_value:
        for key, item in value.items():
            yield (*path, key), schema.values, False
            yield from _fields(schema.values, item, (*path, key))
    elif isinstance(schema, list) and isinstance(value, list) and value:
        yield (*path, 0), schema[0], False
        yield from _fields(schema[0], value[0], (*path, 0))


def _set(document, path, value):
    copy = json.loads(json.dumps(document))
    target = copy
    for key in path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return copy


_DELETE = object()


def _numbers(value, path=()):
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return
    if isinstance(value, int | float):
        yield path
    elif isinstance(value, list):
        for i, item in enumerate(value[:2]):
            yield from _numbers(item, (*path, i))
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from _numbers(item, (*path, key))


def _refused(format_: Format, document, what: str) -> None:
    with pytest.raises(InputError) as refused:
        format_.validate(document, "file")
    message = str(refused.value)
    assert message.startswith("file") and "\n" not in message, f"{what}: {message!r}"


def test_each_format_refuses_a_foreign_value_a_nan_or_a_missing_key_in_every_field(written):
    _, files = written
    checked = 0
    for path in files:
        format_ = _fitting(path)
        document = _documents(path)[0]
        body = {k: v for k, v in document.items() if k != format_.version_key}
        _refused(format_, {**body, format_.version_key: "v2f-other/0"} if format_.version else FOREIGN, "version")
        for field, schema, required in _fields(format_.schema, body):
            stamped = format_.stamped
            if schema is not json_value and not (isinstance(schema, mapping) and schema.values is json_value):
                _refused(format_, stamped(_set(body, field, FOREIGN)), f"{path.name} {field}: foreign")
            if required:
                _refused(format_, stamped(_set(body, field, _DELETE)), f"{path.name} {field}: missing")
            checked += 1
        for field in _numbers(body):
            _refused(format_, stamped(_set(body, field, math.nan)), f"{path.name} {field}: NaN")
    assert checked > 500  # every typed field of every written format, not a handful


def _mutate(path: Path, change) -> None:
    lines = path.read_text().splitlines()
    documents = [json.loads(line) for line in lines] if path.suffix == ".jsonl" else [json.loads(path.read_text())]
    change(documents[0])
    text = "\n".join(json.dumps(d) for d in documents) + "\n" if path.suffix == ".jsonl" else json.dumps(documents[0])
    path.write_text(text)


READERS = {
    # file, the change, the command reading it (ROOT: the copied tree), what it writes
    "replay: run.json": ("run/run.json", lambda d: d.update(policy=FOREIGN), ["replay", "ROOT/run"], None),
    "replay: result.json": ("run/result.json", lambda d: d["log"].update(events=5), ["replay", "ROOT/run"], None),
    "export: recording.json": (
        "run/recording.json",
        lambda d: d["episode"].update(seed=1.5),
        ["export", "lerobot", "ROOT/run", "--out", "ROOT/out"],
        "ROOT/out",
    ),
    "train-bc: info.json": (
        "data/meta/info.json",
        lambda d: d.update(fps="fast"),
        ["train-bc", "ROOT/data", "--epochs", "5", "--out", "ROOT/out", "--quiet"],
        "ROOT/out",
    ),
    "learned policy: metadata.json": (
        "policy/metadata.json",
        lambda d: d["training"].update(kinds_right=2.0),
        ["run", "--backend", "sim", "--policy", "learned:ROOT/policy", "--cultivar", "Ajwa", "--out", "ROOT/out"],
        "ROOT/out",
    ),
    "report: results.jsonl": (
        "campaign/results.jsonl",
        lambda d: d.update(success="yes"),
        ["report", "ROOT/campaign"],
        None,
    ),
    "campaign: campaign.json": (
        "campaign/campaign.json",
        lambda d: d.update(seed="five"),
        ["campaign", "--config", "ROOT/campaign.toml", "--workers", "1", "--out", "ROOT/campaign"],
        None,
    ),
}


@pytest.mark.parametrize("case", sorted(READERS))
def test_each_reader_refuses_a_file_that_does_not_fit_its_format(written, tmp_path, capsys, case):
    root, _ = written
    copy = tmp_path / "copy"
    shutil.copytree(root, copy, symlinks=True)
    name, change, command, output = READERS[case]
    _mutate(copy / name, change)
    capsys.readouterr()
    status = main([part.replace("ROOT", str(copy)) for part in command])
    error = capsys.readouterr().err
    assert status == 2 and error.startswith("v2f: error: ") and error.count("\n") == 1, error
    assert Path(name).name in error
    if output is not None:
        assert not Path(output.replace("ROOT", str(copy))).exists()


def test_docs_formats_lists_every_declared_format():
    import importlib
    import pkgutil

    import v2f

    for module in pkgutil.walk_packages(v2f.__path__, "v2f."):
        if not module.name.endswith("__main__"):
            importlib.import_module(module.name)  # every format registers itself where it is declared
    table = (Path(__file__).resolve().parents[1] / "docs" / "formats.md").read_text()
    rows = {line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| ")}
    assert len(FORMATS) >= 10
    for description, format_ in FORMATS.items():
        assert description in rows, f"docs/formats.md has no row for the format {description!r}"
        assert format_.version is None or format_.version in table
