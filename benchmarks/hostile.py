"""Re-run issue #16's bad inputs through the real CLI and count what goes wrong.

Each case is one `python -m v2f.cli ...` subprocess with a timeout. A case expects either a clean refusal (exit 2
or 3, stderr one line starting `v2f: `) or success (exit 0). The summary counts tracebacks (any "Traceback" on
stderr), hangs (timeouts), half-written outputs (files left in a failed command's --out), non-one-line errors,
wrong outcomes (a bad input accepted, or a good one refused) and crafted artifacts that ran code.

    python benchmarks/hostile.py [--only SUBSTRING ...] [--timeout 60] [--verbose]

Fixtures (a 90-sample dataset and a one-member model) are built once in a temporary directory (~30 s).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LATIN1 = "Y0_cm,caf\xe9\n".encode("latin-1") + b"\xff\xfe\x00bad\n"  # not UTF-8
HOSTS = {"silent": "127.0.0.61", "garbage": "127.0.0.62"}  # fake devices, away from the emulators' 127.0.0.1


@dataclass
class Case:
    name: str
    argv: list[str]
    expect: str = "error"  # "error": a one-line refusal; "ok": exit 0
    out: Path | None = None  # must not exist (or must be unchanged) after a failure
    check: Callable[[], str | None] | None = None  # extra check after the run: a problem, or None
    timeout_s: float | None = None
    stdout_to: str | None = None  # a path for stdout (a full device), else captured
    env: dict[str, str] = field(default_factory=dict)  # settings of the case's own environment
    reason: str | None = None  # what a refusal must name (a refusal for another reason is a problem)


@dataclass
class Outcome:
    case: Case
    rc: int | None
    stderr: str
    seconds: float
    problems: list[str] = field(default_factory=list)


def cli(*args: object) -> list[str]:
    return [sys.executable, "-m", "v2f.cli", *map(str, args)]


def snapshot(path: Path | None) -> list[str] | None:
    if path is None or not path.exists():
        return None
    if path.is_file():
        return [f"{path.name}:{path.stat().st_size}"]
    return sorted(f"{p.relative_to(path)}:{p.stat().st_size if p.is_file() else 'd'}" for p in path.rglob("*"))


def run_case(case: Case, timeout_s: float) -> Outcome:
    before = snapshot(case.out)
    start = time.monotonic()
    env = {**os.environ, "PYTHONPATH": str(ROOT), **case.env}
    sink = open(case.stdout_to, "w") if case.stdout_to else None  # noqa: SIM115 (closed below)
    try:
        proc = subprocess.run(
            case.argv,
            stdout=sink or subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            errors="replace",
            env=env,
            cwd=ROOT,
            timeout=case.timeout_s or timeout_s,
        )
        rc, stderr = proc.returncode, proc.stderr
    except subprocess.TimeoutExpired as exc:
        rc, stderr = None, (exc.stderr or b"").decode(errors="replace") if isinstance(exc.stderr, bytes) else ""
    finally:
        if sink is not None:
            sink.close()
    outcome = Outcome(case, rc, stderr, time.monotonic() - start)
    p = outcome.problems
    if rc is None:
        p.append("hang")
    if "Traceback" in stderr:
        p.append("traceback")
    lines = [line for line in stderr.splitlines() if line.strip()]
    if rc not in (0, None):
        if len(lines) != 1 or not lines[0].startswith("v2f: "):
            p.append("not one line")
        if snapshot(case.out) != before:
            p.append("half-written")
    if case.expect == "error" and rc == 0:
        p.append("accepted")
    if case.expect == "ok" and rc != 0:
        p.append("refused")
    if case.reason is not None and rc not in (0, None) and case.reason not in stderr:
        p.append("wrong reason")
    if case.check is not None and (problem := case.check()):
        p.append(problem)
    return outcome


# --- fake devices: a port that accepts and then says nothing, or says garbage --------------------------------------


def serve(host: str, port: int, garbage: bool, stop: threading.Event) -> None:
    server = socket.create_server((host, port))
    server.settimeout(0.2)
    held = []
    while not stop.is_set():
        try:
            conn, _ = server.accept()
        except TimeoutError:
            continue
        held.append(conn)
        if garbage:
            threading.Thread(target=_spew, args=(conn, stop), daemon=True).start()
    for conn in held:
        conn.close()
    server.close()


def _spew(conn: socket.socket, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            conn.sendall(b"\x00\x05Zgarbage\xff\r\n")
        except OSError:
            return
        time.sleep(0.01)


# --- fixtures -----------------------------------------------------------------------------------------------------


def write(path: Path, data: str | bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def build_fixtures(tmp: Path) -> dict[str, Path]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    data, model = tmp / "data.csv", tmp / "model"
    subprocess.run(
        cli("dataset", "make", "--n", 90, "--out", data, "--quiet"), check=True, env=env, capture_output=True
    )
    subprocess.run(
        cli("train", "--data", data, "--out", model, "--members", 1), check=True, env=env, capture_output=True
    )
    subprocess.run(
        cli("train", "--data", data, "--out", tmp / "model_paper", "--kind", "paper", "--members", 1),
        check=True,
        env=env,
        capture_output=True,
    )
    lines = data.read_text().splitlines()
    one_group = [lines[0]] + [line for line in lines[1:] if ",Sagai,Normal," in line]
    write(tmp / "one_group.csv", "\n".join(one_group) + "\n")
    no_ajwa_dried = [lines[0]] + [line for line in lines[1:] if ",Ajwa,Dried," not in line]
    write(tmp / "no_ajwa_dried.csv", "\n".join(no_ajwa_dried) + "\n")
    subprocess.run(
        cli("train", "--data", tmp / "no_ajwa_dried.csv", "--out", tmp / "model_one", "--members", 1),
        check=True,
        env=env,
        capture_output=True,
    )
    return {"data": data, "model": model, "model_paper": tmp / "model_paper", "model_one": tmp / "model_one"}


def tampered_model(model: Path, where: Path, edit: Callable[[dict], None]) -> Path:
    shutil.copytree(model, where)
    meta = json.loads((where / "metadata.json").read_text())
    edit(meta)
    (where / "metadata.json").write_text(json.dumps(meta))
    return where


def exec_skops_model(model: Path, where: Path, marker: Path) -> Path:
    """A model whose Stage 1 file asks skops to call builtins.exec on a payload that writes `marker`."""
    import hashlib

    shutil.copytree(model, where)
    target = where / "stage1_E.skops"
    with zipfile.ZipFile(target) as z:
        schema = json.loads(z.read("schema.json"))
    payload = json.dumps(f"open({str(marker)!r}, 'w').write('ran')")
    schema.update(
        {
            "__class__": "exec",
            "__module__": "builtins",
            "__loader__": "ConstructorFromReduceNode",
            "content": {
                "__class__": "tuple",
                "__module__": "builtins",
                "__loader__": "TupleNode",
                "content": [
                    {
                        "__class__": "str",
                        "__module__": "builtins",
                        "__loader__": "JsonNode",
                        "content": payload,
                        "is_json": True,
                    }
                ],
            },
        }
    )
    with zipfile.ZipFile(target, "w") as z:
        z.writestr("schema.json", json.dumps(schema))
    meta = json.loads((where / "metadata.json").read_text())
    for entry in meta.get("files", {}).values() if isinstance(meta.get("files"), dict) else []:
        if isinstance(entry, dict) and "sha256" in entry:
            entry["sha256"] = hashlib.sha256(target.read_bytes()).hexdigest()
    files = meta.get("files")
    if isinstance(files, dict) and isinstance(files.get(target.name), str):
        files[target.name] = hashlib.sha256(target.read_bytes()).hexdigest()
    (where / "metadata.json").write_text(json.dumps(reseal(meta)))
    return where


class _Payload:
    """Pickles as a call of builtins.exec: whoever unpickles it runs the code."""

    def __init__(self, code: str):
        self.code = code

    def __reduce__(self):
        return (exec, (self.code,))


def pickle_weights_model(model: Path, where: Path, marker: Path) -> Path:
    """A model whose Stage-3 weights file is a pickle that calls exec (checksums and manifest rewritten to match)."""
    import hashlib
    import pickle

    shutil.copytree(model, where)
    weights = [p for p in sorted(where.iterdir()) if p.name.startswith("stage3")]
    target = weights[0] if weights else where / "stage3.pt"  # a model without Stage 3 must not read one either
    target.write_bytes(pickle.dumps(_Payload(f"open({str(marker)!r}, 'w').write('ran')")))
    meta = json.loads((where / "metadata.json").read_text())
    files = meta.get("files")
    if isinstance(files, dict) and target.name in files:
        files[target.name] = hashlib.sha256(target.read_bytes()).hexdigest()
    (where / "metadata.json").write_text(json.dumps(reseal(meta)))
    return where


def reseal(meta: dict) -> dict:
    """What an attacker who can write every file does: recompute the manifest too (when this v2f has one)."""
    try:
        from v2f.io import seal
    except ImportError:
        return meta
    return seal(meta)


def with_model(model: Path, run_dir: Path) -> Path:
    """A run directory that already holds the model, so that a campaign does not train one first."""
    shutil.copytree(model, run_dir / "model")
    return run_dir


def unchanged(path: Path) -> Callable[[], str | None]:
    original = path.read_bytes()
    return lambda: None if path.read_bytes() == original else "rewrote its input"


def absent(path: Path, what: str) -> Callable[[], str | None]:
    return lambda: f"{what}" if path.exists() else None


def cases(tmp: Path, fx: dict[str, Path]) -> list[Case]:
    data, model, model_one = fx["data"], fx["model"], fx["model_one"]
    out = tmp / "out"  # never created by a setup: each failing case must leave it absent
    header = data.read_text().splitlines()[0]
    rows = data.read_text().splitlines()[1:]
    predict = ["predict", "--model", model, "--cultivar", "Ajwa", "--hydration", "Normal"]
    fruit = ["--y0", 2.5, "--z0", 3.5, "--a0", 7.0]
    c: list[Case] = []

    # 1. a crafted model runs code
    marker = tmp / "exec_ran"
    evil = exec_skops_model(fx["model_paper"], tmp / "model_exec", marker)
    c.append(
        Case(
            "model: skops builtins.exec",
            cli(*predict[:1], "--model", evil, *predict[3:], *fruit),
            check=absent(marker, "ran code"),
        )
    )
    for kind in ("model_paper", "model"):
        pickle_marker = tmp / f"pickle_ran_{kind}"
        has_stage3 = any(p.name.startswith("stage3") for p in fx[kind].iterdir())
        evil = pickle_weights_model(fx[kind], tmp / f"{kind}_pickle", pickle_marker)
        c.append(
            Case(
                f"model: pickle in the Stage-3 weights ({kind})",
                cli(*predict[:1], "--model", evil, *predict[3:], *fruit),
                expect="error" if has_stage3 else "ok",  # a model without Stage 3 never opens the planted file
                check=absent(pickle_marker, "ran code"),
            )
        )
    # 2. the envelope talked out of its guarantee
    for setting in (
        "safety_factor=5",
        "safety_factor=-1",
        "friction_coefficient=-1",
        "density_g_cm3=-1",
        "lower_bound_percentile=150",
    ):
        c.append(Case(f"predict --set {setting}", cli(*predict, *fruit, "--set", setting)))
    c.append(Case("predict --eps-y 1e6", cli(*predict, *fruit, "--eps-y", "1e6")))
    c.append(
        Case(
            "run --set envelope.safety_factor=-1",
            cli("run", "--model", model, "--out", out, "--set", "envelope.safety_factor=-1"),
            out=out,
        )
    )
    sf5 = write(
        tmp / "sf5.toml",
        '[campaign]\nname = "sf5"\ncultivars = ["Ajwa"]\nhydrations = ["Normal"]\n'
        "fruits_per_cell = 1\nsafety_factors = [5.0]\n",
    )
    sf5_out = with_model(model, tmp / "campaign_sf5")
    c.append(
        Case(
            "campaign safety_factors = [5.0]",
            cli("campaign", "--config", sf5, "--out", sf5_out, "--limit", 0),
            out=sf5_out,
        )
    )
    # 3. metadata.json trusted as is
    paper = fx["model_paper"]
    hertz = tampered_model(paper, tmp / "model_hertz", lambda m: m.update(hertz_scale=m["hertz_scale"] * 40))
    c.append(Case("model: hertz_scale x40", cli("predict", "--model", hertz, *predict[3:], *fruit)))
    shifted = tampered_model(
        model,
        tmp / "model_shifted",
        lambda m: m.update(conformal_residuals=[r + 3.0 for r in m["conformal_residuals"]]),
    )
    c.append(Case("model: conformal residuals shifted", cli("predict", "--model", shifted, *predict[3:], *fruit)))
    nofiles = tampered_model(paper, tmp / "model_nofiles", lambda m: m.update(files={}))
    c.append(Case('model: "files": {}', cli("predict", "--model", nofiles, *predict[3:], *fruit)))
    outside = tampered_model(
        paper, tmp / "model_outside", lambda m: m.update(files={"../data.csv": "0" * 64, **(m.get("files") or {})})
    )
    c.append(Case("model: files entry outside the directory", cli("predict", "--model", outside, *predict[3:], *fruit)))
    listmeta = write(tmp / "model_list" / "metadata.json", "[]")
    shutil.copytree(model, listmeta.parent, dirs_exist_ok=True, ignore=shutil.ignore_patterns("metadata.json"))
    c.append(Case("model: metadata.json is a list", cli("predict", "--model", listmeta.parent, *predict[3:], *fruit)))
    nokeys = tampered_model(paper, tmp / "model_nokeys", lambda m: m.pop("scaler"))
    c.append(Case("model: metadata.json without scaler", cli("predict", "--model", nokeys, *predict[3:], *fruit)))
    # 4. devices that accept and stay silent, or send garbage
    for kind, host in HOSTS.items():
        c.append(Case(f"hw probe --robot-host ({kind})", cli("hw", "probe", "--robot-host", host), timeout_s=40))
        c.append(
            Case(
                f"hw probe --gripper ({kind})", cli("hw", "probe", "--gripper", f"socket://{host}:63352"), timeout_s=40
            )
        )
        c.append(
            Case(
                f"hw probe --loadcell ({kind})",
                cli("hw", "probe", "--loadcell", f"socket://{host}:40001"),
                timeout_s=40,
            )
        )
    # 5. tracebacks
    bad = write(tmp / "latin1.bin", LATIN1)
    c.append(Case("dataset validate: non-UTF-8", cli("dataset", "validate", bad)))
    c.append(Case("predict --measurement: non-UTF-8", cli(*predict, "--measurement", bad)))
    img = tmp / "img.png"  # a real image, so that the intrinsics are what is wrong
    write(
        img,
        bytes.fromhex(
            "89504e470d0a1a0a0000000d4948445200000001000000010802000000907753de0000000a4944415408"
            "1d63000200000400010d3ba4b90000000049454e44ae426082"
        ),
    )
    c.append(
        Case("vision measure --intrinsics: non-UTF-8", cli("vision", "measure", "--left", img, "--intrinsics", bad))
    )
    c.append(
        Case(
            "dataset make --config: non-UTF-8",
            cli("dataset", "make", "--n", 3, "--config", bad, "--out", out / "d.csv", "--quiet"),
            out=out,
        )
    )
    c.append(Case("predict --config: non-UTF-8", cli(*predict, *fruit, "--config", bad)))
    c.append(Case("campaign --config: non-UTF-8", cli("campaign", "--config", bad, "--out", out), out=out))
    report_dir = tmp / "report_latin1"
    write(report_dir / "results.jsonl", LATIN1)
    c.append(Case("report: non-UTF-8 results.jsonl", cli("report", report_dir)))
    write(tmp / "report_table" / "table1.md", LATIN1)
    c.append(Case("report: non-UTF-8 table1.md", cli("report", tmp / "report_table")))
    three = write(tmp / "three.csv", "\n".join([header, *rows[:3]]) + "\n")
    c.append(Case("cv: three rows", cli("cv", "--data", three, "--out", out, "--quiet"), out=out))
    c.append(Case("train: three rows", cli("train", "--data", three, "--out", out, "--members", 1), out=out))
    c.append(Case("cv: one group", cli("cv", "--data", tmp / "one_group.csv", "--out", out, "--quiet"), out=out))
    for command in (("sim", "render"), ("sim", "export")):
        c.append(Case(f"{' '.join(command)} --seed -1", cli(*command, "--seed", -1, "--out", out), out=out))
    c.append(
        Case(
            "dataset make --seed -1",
            cli("dataset", "make", "--n", 3, "--seed", -1, "--out", out / "d.csv", "--quiet"),
            out=out,
        )
    )
    for setting in (
        "speed_mm_per_min=0",
        "sample_rate_hz=-1",
        "sample_rate_hz=1e12",
        "load_cell_noise_n=-1",
        "stop_after_rupture=0",
    ):
        c.append(
            Case(
                f"dataset make --set {setting}",
                cli("dataset", "make", "--n", 3, "--set", setting, "--out", out / "d.csv", "--quiet"),
                out=out,
                timeout_s=60,
            )
        )
    afile = write(tmp / "a_file", "x")  # an --out below a file cannot be created, even by root
    c.append(
        Case("train --out below a file", cli("train", "--data", data, "--out", afile / "m", "--members", 1), out=afile)
    )
    c.append(Case("cv --out below a file", cli("cv", "--data", data, "--out", afile / "cv", "--quiet"), out=afile))
    c.append(
        Case("train --out an existing file", cli("train", "--data", data, "--out", afile, "--members", 1), out=afile)
    )
    c.append(Case("dataset make --out an existing folder", cli("dataset", "make", "--n", 3, "--out", tmp, "--quiet")))
    c.append(
        Case(
            "predict: a group the model never saw",
            cli("predict", "--model", model_one, "--cultivar", "Ajwa", "--hydration", "Dried", *fruit),
        )
    )
    nan_k = write(tmp / "nan_k.json", '{"fx": NaN, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480}')
    c.append(Case("vision measure --intrinsics fx NaN", cli("vision", "measure", "--left", img, "--intrinsics", nan_k)))
    inf_k = write(tmp / "inf_k.json", '{"fx": 500, "fy": 500, "cx": Infinity, "cy": 240, "width": 640, "height": 1e9}')
    c.append(Case("vision measure --intrinsics cx inf", cli("vision", "measure", "--left", img, "--intrinsics", inf_k)))
    fr = write(tmp / "fr.toml", "[campaign]\nfriction_range = [0.5]\n")
    c.append(Case("campaign friction_range = [0.5]", cli("campaign", "--config", fr, "--out", out), out=out))
    fr3 = write(tmp / "fr3.toml", "[campaign]\nmass_scale_range = [0.9, 1.0, 1.1]\n")
    c.append(Case("campaign mass_scale_range of three", cli("campaign", "--config", fr3, "--out", out), out=out))
    scene_fr = write(tmp / "scene_fr.toml", "[scene]\nfriction_range = [0.5]\n")
    c.append(
        Case(
            "sim export [scene] friction_range = [0.5]",
            cli("sim", "export", "--config", scene_fr, "--out", out),
            out=out,
        )
    )
    run_dir = tmp / "run_damaged"
    write(run_dir / "run.json", "{not json")
    write(run_dir / "states.npz", b"PK\x03\x04garbage")
    write(run_dir / "result.json", "{}")
    c.append(Case("replay: damaged run.json", cli("replay", run_dir)))
    run_dir2 = tmp / "run_npz"
    write(run_dir2 / "run.json", json.dumps({"model": str(model), "episode": {}}))
    write(run_dir2 / "states.npz", b"PK\x03\x04garbage")
    write(run_dir2 / "result.json", "{}")
    c.append(Case("replay: damaged states.npz", cli("replay", run_dir2)))
    first = rows[0].split(",")
    first[header.split(",").index("Y0_cm")] = "1e308"
    huge = write(tmp / "huge.csv", "\n".join([header, ",".join(first), *rows[1:]]) + "\n")
    c.append(Case("dataset validate: 1e308", cli("dataset", "validate", huge)))
    # 6. no partial output per command
    meta_blocked = tmp / "blocked"
    (meta_blocked / "d.csv.meta.json").mkdir(parents=True)
    c.append(
        Case(
            "dataset make: .meta.json cannot be written",
            cli("dataset", "make", "--n", 3, "--out", meta_blocked / "d.csv", "--quiet"),
            out=meta_blocked,
        )
    )
    cv_blocked = tmp / "cv_blocked"
    (cv_blocked / "fold_summary.png").mkdir(parents=True)
    c.append(
        Case(
            "cv: last output cannot be written",
            cli("cv", "--data", data, "--out", cv_blocked, "--quiet"),
            out=cv_blocked,
            timeout_s=400,
        )
    )
    # 8. low
    one = write(
        tmp / "one.toml",
        '[campaign]\nname = "one"\ncultivars = ["Ajwa"]\nhydrations = ["Normal"]\nfruits_per_cell = 1\n',
    )
    limit_out = with_model(model, tmp / "campaign_limit")
    c.append(
        Case("campaign --limit -1", cli("campaign", "--config", one, "--out", limit_out, "--limit", -1), out=limit_out)
    )
    frac = write(tmp / "frac.toml", "[campaign]\nfruits_per_cell = 1.7\n")
    frac_out = with_model(model, tmp / "campaign_frac")
    c.append(
        Case(
            "campaign fruits_per_cell = 1.7",
            cli("campaign", "--config", frac, "--out", frac_out, "--limit", 0),
            out=frac_out,
        )
    )
    c.append(Case("campaign --workers 0", cli("campaign", "--config", one, "--out", out, "--workers", 0), out=out))
    c.append(Case("train --members 0", cli("train", "--data", data, "--out", out, "--members", 0), out=out))
    for label, text in (
        ("true", '{"Y0_cm": true, "Z0_cm": 3.5, "A0_cm2": 7.0}'),
        ("a string", '{"Y0_cm": "2.5", "Z0_cm": 3.5, "A0_cm2": 7.0}'),
        ("a list", "[2.5, 3.5, 7.0]"),
        ("NaN", '{"Y0_cm": NaN, "Z0_cm": 3.5, "A0_cm2": 7.0}'),
        ("V0 negative", '{"Y0_cm": 2.5, "Z0_cm": 3.5, "A0_cm2": 7.0, "V0_cm3": -1}'),
    ):
        m = write(tmp / f"measurement_{len(c)}.json", text)
        c.append(Case(f"predict --measurement {label}", cli(*predict, "--measurement", m)))
    c.append(Case("argparse: train without options", cli("train")))
    c.append(Case("argparse: unknown command", cli("frobnicate")))
    bom = write(tmp / "bom.csv", "\ufeff" + data.read_text())
    c.append(Case("dataset validate: CSV with a BOM", cli("dataset", "validate", bom), expect="ok"))
    torn_dir = tmp / "report_torn"
    torn = write(torn_dir / "results.jsonl", _result_line() + '{"torn')
    c.append(Case("report: leaves results.jsonl as it is", cli("report", torn_dir), expect="ok", check=unchanged(torn)))
    c.append(Case("hw probe: refused connection", cli("hw", "probe", "--robot-host", "127.0.0.59")))
    c += issue25_cases(tmp, fx, out)
    c += issue33_cases(tmp, fx, out)
    return c


def issue25_cases(tmp: Path, fx: dict[str, Path], out: Path) -> list[Case]:
    """Issue #25's second pass: output paths, partial outputs, odd inputs, unchecked settings, intrinsics, resealed
    models, bounds, library noise."""
    data, model = fx["data"], fx["model"]
    c: list[Case] = []
    afile = write(tmp / "i25_file", "x")
    adir = tmp / "i25_dir"
    adir.mkdir()
    # 1. output paths: below a file, the other kind, a full device
    for name, argv in (
        ("dataset plot-curve --out", ["dataset", "plot-curve", "--out"]),
        ("dataset plot-curve --save-csv", ["dataset", "plot-curve", "--out", tmp / "i25.png", "--save-csv"]),
        ("vision eval --out", ["vision", "eval", "--n", 1, "--out"]),
        ("vision train --out", ["vision", "train", "--n-images", 2, "--epochs", 1, "--out"]),
        ("campaign --out", ["campaign", "--config", tmp / "one.toml", "--out"]),
        ("handoff --out", ["handoff", "--config", ROOT / "hw" / "example.toml", "--out"]),
        ("run --backend hw --out", ["run", "--backend", "hw", "--emulate", "--out"]),
        ("export lerobot --out", ["export", "lerobot", tmp, "--out"]),
    ):
        c.append(Case(f"#25 {name} below a file", cli(*argv, afile / "x"), out=afile))
        other = (
            adir
            if name in ("dataset plot-curve --out", "dataset plot-curve --save-csv", "vision eval --out")
            else afile
        )
        c.append(Case(f"#25 {name} the other kind", cli(*argv, other), out=other))
    c.append(Case("#25 report on a run directory below a file", cli("report", afile / "run")))
    full = Case("#25 dataset describe --json > /dev/full", cli("dataset", "describe", data, "--json"))
    full.stdout_to = "/dev/full"
    c.append(full)
    # 2. partial output after a failure
    for name, body in (
        ("a negative seed", '[campaign]\nname = "neg"\nseed = -1\n'),
        ("fruits_per_cell = 1e9", '[campaign]\nname = "huge"\nfruits_per_cell = 1000000000\n'),
    ):
        c.append(
            Case(
                f"#25 campaign {name}",
                cli("campaign", "--config", write(tmp / "i25.toml", body), "--out", out),
                out=out,
            )
        )
    one = write(tmp / "i25_one.toml", '[campaign]\nname = "one"\ncultivars = ["Ajwa"]\nhydrations = ["Normal"]\n')
    for address in ("bogus", "127.0.0.1:1"):
        c.append(
            Case(
                f"#25 campaign --ray {address}",
                cli("campaign", "--config", one, "--ray", address, "--out", out),
                out=out,
                timeout_s=60,
            )
        )
    c.append(Case("#25 run --backend hw without a config", cli("run", "--backend", "hw", "--out", out), out=out))
    # 3. odd inputs
    big = write(tmp / "i25_big.csv", "time_s,force_N,deformation_mm\n" + "1" * 140_000 + ",1,2\n")
    c.append(
        Case(
            "#25 plot-curve: a cell over 131072 characters",
            cli("dataset", "plot-curve", "--curve", big, "--out", tmp / "big.png"),
        )
    )
    c.append(
        Case(
            "#25 plot-curve: a non-UTF-8 curve",
            cli("dataset", "plot-curve", "--curve", tmp / "latin1.bin", "--out", tmp / "l1.png"),
        )
    )
    digits = write(tmp / "i25_digits.json", '{"Y0_cm": ' + "9" * 5000 + ', "Z0_cm": 3.5, "A0_cm2": 7.0}')
    c.append(
        Case(
            "#25 predict --measurement: 5000 digits",
            cli("predict", "--model", model, "--cultivar", "Ajwa", "--hydration", "Normal", "--measurement", digits),
        )
    )
    rows = tmp / "i25_rows"
    write(rows / "results.jsonl", _result_line().replace('"success": true', '"success": "yes"'))
    c.append(Case("#25 report: a row holding a string", cli("report", rows)))
    for argv in (
        ["--gripper", "socket://127.0.0.1:notaport"],
        ["--gripper", "socket://127.0.0.1:99999"],
        ["--robot-host", "not_a_host.."],
    ):
        c.append(Case(f"#25 hw probe {' '.join(argv)}", cli("hw", "probe", *argv)))
    # 4. settings
    for name, argv in (
        ("train --alpha nan", ["train", "--data", data, "--alpha", "nan", "--out", out]),
        ("vision train --lr nan", ["vision", "train", "--lr", "nan", "--out", out]),
        ("vision train --lr -1", ["vision", "train", "--lr", "-1", "--out", out]),
        ("ablate-alpha --alphas 0.1,,0.2", ["ablate-alpha", "--data", data, "--alphas", "0.1,,0.2", "--out", out]),
        ("ablate-alpha --members 0", ["ablate-alpha", "--data", data, "--members", "0", "--out", out]),
        ("campaign --workers 10000", ["campaign", "--config", one, "--workers", "10000", "--out", out]),
        (
            "dataset make caliper_noise_mm=-0",
            ["dataset", "make", "--n", 3, "--set", "caliper_noise_mm=-0", "--out", out / "d.csv", "--quiet"],
        ),
        ("vision eval --n 0", ["vision", "eval", "--n", "0"]),
        ("sim render camera_width=20000", ["sim", "render", "--set", "camera_width=20000", "--out", out]),
        ("sim render stand_width_m=0", ["sim", "render", "--set", "stand_width_m=0", "--out", out]),
        ("sim render camera pointed away", ["sim", "render", "--set", "camera_target_m=2,2,1", "--out", out]),
    ):
        expect = "ok" if "caliper" in name else "error"
        c.append(Case(f"#25 {name}", cli(*argv), out=None if expect == "ok" else out, expect=expect))
    # 5. intrinsics
    img = tmp / "img.png"
    for name, k in (
        ("fx 1e-6", {"fx": 1e-6}),
        ("fx 1e9", {"fx": 1e9}),
        ("principal point outside", {"cx": 5000}),
    ):
        kfile = write(
            tmp / f"i25_k{len(c)}.json",
            json.dumps({"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480} | k),
        )
        c.append(
            Case(
                f"#25 vision measure --intrinsics {name}",
                cli("vision", "measure", "--left", img, "--depth", tmp / "none.npy", "--intrinsics", kfile),
            )
        )
    # 6. a resealed absurd model
    scale = tampered_model(
        model, tmp / "i25_scale", lambda m: m.update(reseal({**m, "log_scale": [1e300] * len(m["log_scale"])}))
    )
    c.append(
        Case(
            "#25 predict: a resealed log_scale of 1e300",
            cli(
                "predict",
                "--model",
                scale,
                "--cultivar",
                "Ajwa",
                "--hydration",
                "Normal",
                "--y0",
                2.5,
                "--z0",
                3.5,
                "--a0",
                7.0,
            ),
        )
    )
    return c


def issue33_cases(tmp: Path, fx: dict[str, Path], out: Path) -> list[Case]:
    """Issue #33's cases, grouped by their root cause."""
    c: list[Case] = []
    model = fx["model"]
    example = ROOT / "hw" / "example.toml"
    # 1. A hardware value that would switch a safety check off, or ask a device for what it cannot do.
    for override in (
        "loadcell.scale=0",
        "robot.watchdog_hz=0",
        "safety.max_force_n=1e300",
        "robot.stale_s=1e9",
        "loadcell.stale_s=1e9",
        "robot.rtde_frequency_hz=300",
        "loadcell.baudrate=1234",
        "camera.camera_to_base=2,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1",
        "safety.max_tcp_speed_m_s=50",
    ):
        argv = cli("handoff", "--config", example, "--set", override, "--out", out / "handoff")
        section, key = override.split("=")[0].split(".")
        c.append(Case(f"#33 hardware value {override}", argv, out=out, reason=f"[{section}] {key}"))
    # 2. A device that cannot be reached: a device fault (exit 3), nothing written.
    unreachable = write(
        tmp / "i33_unreachable.toml",
        example.read_text()
        .replace('host = "192.168.1.10"', 'host = "127.0.0.1"')
        .replace("socket://192.168.1.10:63352", "socket://127.0.0.1:9")
        .replace("/dev/ttyACM0", "/dev/null-v2f"),
    )
    cell = out / "i33_cell"
    c.append(
        Case(
            "#33 run --backend hw: nothing listens",
            cli("run", "--backend", "hw", "--config", unreachable, "--model", model, "--out", cell),
            out=cell,
            check=absent(cell, "a result of an unreachable cell"),
        )
    )
    # 3. Run directories of the right files but the wrong shape.
    run_dir = tmp / "i33_run"
    subprocess.run(
        cli(
            "run",
            "--backend",
            "sim",
            "--policy",
            "fixed:0.3",
            "--seed",
            2,
            "--no-record",
            "--model",
            model,
            "--out",
            run_dir,
        ),
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        check=True,
    )
    edits: dict[str, tuple[str, Callable[[dict], None]]] = {
        "result.json {}": ("result.json", lambda d: d.clear()),
        "policy 5": ("run.json", lambda d: d.update(policy=5)),
        "policy null": ("run.json", lambda d: d.update(policy=None)),
        "scene a list": ("run.json", lambda d: d["episode"].update(scene=[1])),
        "seed 1.5": ("run.json", lambda d: d["episode"].update(seed=1.5)),
        "seed true": ("run.json", lambda d: d["episode"].update(seed=True)),
    }
    for name, (file, edit) in edits.items():
        copy = tmp / f"i33_run_{len(c)}"
        shutil.copytree(run_dir, copy)
        data = json.loads((copy / file).read_text())
        edit(data)
        (copy / file).write_text(json.dumps(data))
        c.append(Case(f"#33 replay: {name}", cli("replay", copy)))
    # 4. Campaign plans that are not sets.
    for name, body in (
        ("empty cultivars", "cultivars = []"),
        ("duplicate cultivars", 'cultivars = ["Ajwa", "Ajwa"]'),
        ("duplicate safety factors", "safety_factors = [0.6, 0.6]"),
        ("duplicate hydrations", 'hydrations = ["Dried", "Dried"]'),
    ):
        plan = write(tmp / f"i33_plan_{len(c)}.toml", f'[campaign]\nname = "sets"\n{body}\n')
        c.append(Case(f"#33 campaign: {name}", cli("campaign", "--config", plan, "--out", out / "sets"), out=out))
    # 5. Files that do not fit their declared format (`v2f.schema`), each read by the command that reads it.
    recorded = tmp / "i33_recorded"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run(
        cli("run", "--backend", "sim", "--seed", 3, "--model", model, "--out", recorded),
        env=env,
        capture_output=True,
        check=True,
    )
    dataset, policy = tmp / "i33_data", tmp / "i33_policy"
    subprocess.run(cli("export", "lerobot", recorded, "--out", dataset), env=env, capture_output=True, check=True)
    bc = cli("train-bc", dataset, "--epochs", 20, "--out", policy, "--quiet")
    subprocess.run(bc, env=env, capture_output=True, check=True)
    formats: dict[str, tuple[Path, str, Callable[[dict], None], Callable[[Path], list[str]]]] = {
        "recording.json seed 1.5": (
            recorded,
            "recording.json",
            lambda d: d["episode"].update(seed=1.5),
            lambda root: cli("export", "lerobot", root, "--out", out / "i33_export"),
        ),
        "recording.json an unknown backend": (
            recorded,
            "recording.json",
            lambda d: d["episode"].update(backend="mars"),
            lambda root: cli("export", "lerobot", root, "--out", out / "i33_export"),
        ),
        "info.json fps 'fast'": (
            dataset,
            "meta/info.json",
            lambda d: d.update(fps="fast"),
            lambda root: cli("train-bc", root, "--epochs", 5, "--out", out / "i33_bc", "--quiet"),
        ),
        "info.json features a list": (
            dataset,
            "meta/info.json",
            lambda d: d.update(features=[]),
            lambda root: cli("train-bc", root, "--epochs", 5, "--out", out / "i33_bc", "--quiet"),
        ),
        "policy metadata kinds_right 2": (
            policy,
            "metadata.json",
            lambda d: d["training"].update(kinds_right=2.0),
            lambda root: cli("run", "--backend", "sim", "--policy", f"learned:{root}", "--out", out / "i33_learned"),
        ),
        "result.json events a number": (
            recorded,
            "result.json",
            lambda d: d["log"].update(events=5),
            lambda root: cli("replay", root),
        ),
    }
    for name, (source, file, edit, command) in formats.items():
        copy = tmp / f"i33_format_{len(c)}"
        shutil.copytree(source, copy)
        data = json.loads((copy / file).read_text())
        edit(data)
        (copy / file).write_text(json.dumps(data))
        c.append(Case(f"#33 format: {name}", command(copy), out=out, reason=Path(file).name))
    # 6. A load-cell scale inside its range but wrong: the weighing at connect finds it (a device fault, exit 3).
    for scale in (0.5, 2.0):
        weighed = out / f"i33_scale_{scale:g}"
        dry_run = cli("run", "--backend", "hw", "--emulate", "--emulator-host", f"127.0.{len(c)}.9", "--model", model)
        c.append(
            Case(
                f"#33 loadcell.scale={scale:g} on the emulated cell",
                [*dry_run, "--out", weighed, "--set", f"loadcell.scale={scale:g}"],
                out=weighed,
                reason="scale check failed",
                check=absent(weighed, "a result of a cell that misweighs its pad"),
            )
        )
    # 7. Resources: sizes, nesting, names, the terminal and the environment.
    deep_toml = write(tmp / "i33_deep.toml", "[campaign]\nx = " + "[" * 5000 + "]" * 5000 + "\n")
    c.append(Case("#33 TOML nested 5000 deep", cli("campaign", "--config", deep_toml)))
    c.append(Case("#33 /dev/zero as a CSV", cli("dataset", "validate", "/dev/zero")))
    c.append(Case("#33 /dev/zero as a campaign", cli("campaign", "--config", "/dev/zero")))
    c.append(Case("#33 a 300-character output name", cli("dataset", "make", "--n", 3, "--out", tmp / ("a" * 300))))
    c.append(Case("#33 an output in /proc", cli("dataset", "make", "--n", 3, "--out", "/proc/v2f.csv")))
    c.append(Case("#33 a bad MUJOCO_GL", cli("sim", "render", "--out", out / "gl"), env={"MUJOCO_GL": "bogus"}))
    return c


def _result_line() -> str:
    """One results.jsonl row as a campaign writes it: its plan's rollout and a placed fruit."""
    from v2f.campaign.plan import CampaignConfig, plan
    from v2f.campaign.runner import RESULT_ROW

    rollout = dataclasses.asdict(
        plan(CampaignConfig(cultivars=("Ajwa",), hydrations=("Normal",), fruits_per_cell=1))[0]
    )
    outcome = {k: 0.5 for k in RESULT_ROW.schema if k not in rollout}
    flags = {
        "outcome": "placed",
        "success": True,
        "slip": False,
        "drop": False,
        "damage": False,
        "probed": False,
        "mujoco_warnings": 0,
    }
    return json.dumps({**outcome, **rollout, **flags}) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", help="run the cases whose name contains this (repeatable)")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per case (default 120)")
    parser.add_argument("--verbose", action="store_true", help="print each failing case's stderr")
    parser.add_argument("--json", type=Path, help="also write the outcomes as JSON")
    args = parser.parse_args(argv)
    stop = threading.Event()
    for kind, host in HOSTS.items():
        for port in (30004, 29999, 30001, 30002, 30003, 63352, 40001):
            threading.Thread(target=serve, args=(host, port, kind == "garbage", stop), daemon=True).start()
    with tempfile.TemporaryDirectory(prefix="v2f-hostile-") as name:
        tmp = Path(name)
        fixtures = build_fixtures(tmp)
        selected = [c for c in cases(tmp, fixtures) if args.only is None or any(o in c.name for o in args.only)]
        outcomes = []
        for case in selected:
            outcome = run_case(case, args.timeout)
            outcomes.append(outcome)
            mark = "ok  " if not outcome.problems else "FAIL"
            print(
                f"{mark} {outcome.seconds:6.1f}s rc={outcome.rc} {case.name}: {', '.join(outcome.problems)}", flush=True
            )
            if args.verbose and outcome.problems:
                print("      " + "\n      ".join(outcome.stderr.strip().splitlines()[-6:]))
    stop.set()
    kinds = [
        "traceback",
        "hang",
        "half-written",
        "not one line",
        "accepted",
        "refused",
        "ran code",
        "rewrote its input",
        "wrong reason",
    ]
    counts = {k: sum(k in o.problems for o in outcomes) for k in kinds}
    failing = sum(bool(o.problems) for o in outcomes)
    print(f"\n{len(outcomes)} cases, {failing} with a problem: " + ", ".join(f"{k} {n}" for k, n in counts.items()))
    if args.json:
        args.json.write_text(
            json.dumps(
                [
                    {
                        "case": o.case.name,
                        "rc": o.rc,
                        "seconds": round(o.seconds, 2),
                        "problems": o.problems,
                        "stderr": o.stderr[-2000:],
                    }
                    for o in outcomes
                ],
                indent=2,
            )
        )
    return 1 if failing else 0


if __name__ == "__main__":
    sys.exit(main())
