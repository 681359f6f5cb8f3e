"""The README's tour of the CLI, command by command, at small sizes: `python tests/readme_tour.py WORKDIR` runs it
in WORKDIR and prints one JSON line per command (what the README says, what ran, the exit status, the last stderr
and stdout lines: a verdict's exit 1 says why on stdout). `tests/test_readme_tour.py` runs it inside an empty network
namespace and reads the README against `TOUR`.

Each entry is (the README's command as written, the argv that runs it here, where stdout goes, the exit statuses
that mean its normal path). Sizes shrink (fewer fruits, epochs, rollouts); paths stay. The real cell's commands run
against the project's twin-backed emulators on loopback: `{host}` and `{emulator}` are filled in from them.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Step:
    readme: str | None  # the README line this covers (None: set-up the tour needs, e.g. a curve file)
    argv: str
    stdout: str | None = None  # a file for stdout, as the README's `> fruit.json`
    ok: tuple[int, ...] = (0,)


# In the order the commands depend on each other (the README groups them by topic).
TOUR: tuple[Step, ...] = (
    Step("v2f dataset make --n 500 --seed 0 --out data/lab.csv", "dataset make --n 160 --seed 0 --out data/lab.csv"),
    Step("v2f dataset validate data/lab.csv", "dataset validate data/lab.csv"),
    Step("v2f dataset describe data/lab.csv [--json]", "dataset describe data/lab.csv"),
    Step("v2f dataset describe data/lab.csv [--json]", "dataset describe data/lab.csv --json"),
    Step(
        "v2f dataset plot-curve --seed 0 --sample 3 --out curve.png",
        "dataset plot-curve --seed 0 --sample 3 --out curve.png",
    ),
    Step(None, "dataset plot-curve --seed 0 --sample 4 --out sample4.png --save-csv my_test.csv"),
    Step(
        "v2f dataset plot-curve --curve my_test.csv --out curve.png",
        "dataset plot-curve --curve my_test.csv --out curve2.png",
    ),
    Step("v2f cv --data data/lab.csv --out runs/cv", "cv --data data/lab.csv --out runs/cv"),
    Step(
        "v2f ablate-alpha --data data/lab.csv --alphas 0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1 --seeds 3 --out runs/ablation",
        "ablate-alpha --data data/lab.csv --alphas 0,1 --seeds 1 --out runs/ablation",
    ),
    Step(
        "v2f ablate-alpha --data data/lab.csv --config experiments/alpha_ablation.toml --out runs/ablation",
        "ablate-alpha --data data/lab.csv --config experiments/alpha_ablation.toml --alphas 0.5 --seeds 1 --out runs/ablation-toml",
    ),
    Step("v2f train --data data/lab.csv --out models/v2f", "train --data data/lab.csv --out models/v2f"),
    Step(
        "v2f predict --model models/v2f --cultivar Ajwa --hydration Normal --y0 2.8 --z0 3.5 --a0 7.5",
        "predict --model models/v2f --cultivar Ajwa --hydration Normal --y0 2.8 --z0 3.5 --a0 7.5",
    ),
    Step(
        "v2f predict ... --set lower_bound_percentile=20",
        "predict --model models/v2f --cultivar Ajwa --hydration Normal --y0 2.8 --z0 3.5 --a0 7.5 --set lower_bound_percentile=20",
    ),
    Step(
        "v2f sim render --cultivar Sagai --hydration Normal --seed 3 --out runs/render",
        "sim render --cultivar Sagai --hydration Normal --seed 3 --out runs/render",
    ),
    Step(
        "v2f sim export --cultivar Ajwa --seed 0 --out runs/scene",
        "sim export --cultivar Ajwa --seed 0 --out runs/scene",
    ),
    Step(
        "v2f sim rollout --policy v2f --episodes 6 --seed 0 --out runs/env",
        "sim rollout --policy v2f --episodes 1 --seed 0 --model models/v2f --out runs/env",
    ),
    Step(
        "v2f sim rollout --policy v2f --episodes 6 --seed 0 --out runs/env",
        "sim rollout --policy fixed:0.5 --episodes 1 --seed 0 --model models/v2f --out runs/env-fixed",
    ),
    Step(
        "v2f sim rollout --policy v2f --episodes 6 --seed 0 --out runs/env",
        "sim rollout --policy random --episodes 1 --seed 0 --out runs/env-random",
    ),
    Step(
        "v2f vision measure --left runs/render/rgb_left.png --depth runs/render/depth.npy --intrinsics runs/render/intrinsics.json",
        "vision measure --left runs/render/rgb_left.png --depth runs/render/depth.npy --intrinsics runs/render/intrinsics.json",
    ),
    Step(
        "v2f vision measure --left L.png --right R.png --intrinsics K.json > fruit.json",
        "vision measure --left runs/render/rgb_left.png --right runs/render/rgb_right.png --intrinsics runs/render/intrinsics.json",
        stdout="fruit.json",
    ),
    Step(
        "v2f predict --model models/v2f --cultivar Barhi --hydration Dried --measurement fruit.json",
        "predict --model models/v2f --cultivar Barhi --hydration Dried --measurement fruit.json",
    ),
    Step("v2f vision eval --n 100 --seed 1000 [--json]", "vision eval --n 2 --seed 1000"),
    Step("v2f vision eval --n 100 --seed 1000 [--json]", "vision eval --n 2 --seed 1000 --json"),
    Step(
        "v2f vision train --n-images 200 --epochs 100 --out models/maskrcnn [--backbone resnet18 --scale 0.5]",
        "vision train --n-images 4 --epochs 1 --out models/maskrcnn --backbone resnet18 --scale 0.25",
    ),
    Step(
        "v2f run --backend sim --cultivar Sagai --hydration Normal --seed 3 --out runs/sagai",
        "run --backend sim --cultivar Sagai --hydration Normal --seed 3 --model models/v2f --out runs/sagai",
        ok=(0, 1),  # placed under the default; the tour's small model may leave it refused (exit 1)
    ),
    Step("v2f replay runs/sagai", "replay runs/sagai"),
    Step(
        "v2f run --backend sim --cultivar Ajwa --seed 1 --out runs/ajwa-1",
        "run --backend sim --cultivar Ajwa --seed 1 --model models/v2f --out runs/ajwa-1",
    ),
    Step("v2f demo --out runs/demo", "demo --model models/v2f --out runs/demo"),
    Step(
        "v2f campaign --config experiments/campaign_smoke.toml --workers 2",
        "campaign --config experiments/campaign_smoke.toml --workers 2 --limit 2",
    ),
    Step(
        "v2f campaign --config experiments/campaign_cells.toml --workers 2",
        "campaign --config experiments/campaign_cells.toml --workers 2 --limit 2",
    ),
    Step(
        "v2f campaign --config experiments/policy_compare.toml --workers 2",
        "campaign --config experiments/policy_compare.toml --workers 2 --limit 2",
    ),
    Step(
        "v2f campaign --config experiments/rig_compare.toml --workers 2",
        "campaign --config experiments/rig_compare.toml --workers 2 --limit 2",
    ),
    Step(
        "v2f run --backend sim --policy fixed:0.5 --cultivar Ajwa --out runs/fixed",
        "run --backend sim --policy fixed:0.5 --cultivar Ajwa --model models/v2f --out runs/fixed",
    ),
    Step(
        "v2f export lerobot runs/ajwa-1 runs/fixed --out runs/lerobot",
        "export lerobot runs/ajwa-1 runs/fixed --out runs/lerobot",
    ),
    Step(
        "v2f campaign --config experiments/bc_demos.toml --workers 2",
        "campaign --config experiments/bc_demos.toml --workers 2 --limit 12",
    ),
    Step("v2f export lerobot runs/bc_demos --out runs/bc_data", "export lerobot runs/bc_demos --out runs/bc_data"),
    Step("v2f train-bc runs/bc_data --out models/bc", "train-bc runs/bc_data --epochs 600 --out models/bc"),
    Step(
        "v2f run --backend sim --policy learned:models/bc --cultivar Ajwa --seed 7 --out runs/learned",
        "run --backend sim --policy learned:models/bc --cultivar Ajwa --seed 7 --model models/v2f --out runs/learned",
    ),
    Step("v2f report runs/campaign_cells", "report runs/campaign_cells"),
    Step(
        "v2f run --backend hw --emulate --out runs/dry",
        "run --backend hw --emulate --emulator-host {fresh} --model models/v2f --out runs/dry",
    ),
    Step(
        "v2f run --backend hw --emulate --policy learned:models/bc --out runs/learned-cell",
        "run --backend hw --emulate --emulator-host {fresh} --policy learned:models/bc --model models/v2f "
        "--out runs/learned-cell",
    ),
    Step("v2f hw emulate --dir runs/emulator", "hw emulate --dir runs/emulator --host {host}"),  # in the background
    Step(
        "v2f hw probe --robot-host 192.168.1.10 --gripper socket://192.168.1.10:63352 --loadcell /dev/ttyACM0",
        "hw probe --robot-host {host} --gripper {gripper} --loadcell {loadcell}",
    ),
    Step(
        "v2f handoff --config hw/example.toml --out runs/handoff [--run-hw [--emulate]]",
        "handoff --config hw/example.toml --model models/v2f --out runs/handoff",
    ),
    Step(
        "v2f handoff --config hw/example.toml --out runs/handoff [--run-hw [--emulate]]",
        "handoff --config hw/example.toml --model models/v2f --out runs/handoff-hw --run-hw --emulate",
    ),
    Step(
        "v2f run --backend hw --config hw/lab.toml --out runs/cell-1",
        "run --backend hw --config {config} --model models/v2f --out runs/cell-1",
    ),
)


def readme_commands(readme: Path) -> list[str]:
    """The `v2f ...` commands of the README's tour block, comments stripped, in order."""
    text = readme.read_text(encoding="utf-8")
    block = re.search(r"## A tour of the CLI\n.*?```sh\n(.*?)```", text, re.S)
    if block is None:
        raise ValueError(f"{readme}: no '## A tour of the CLI' sh block")
    commands = []
    for line in block.group(1).splitlines():
        command = re.split(r"\s+#", line, maxsplit=1)[0].strip()
        if command.startswith("v2f "):
            commands.append(command)
    return commands


def _run_in_process(argv: list[str], stdout_file: str | None) -> tuple[int, str, str]:
    from v2f.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
        except BaseException:
            traceback.print_exc()
            code = -1
    if stdout_file:
        Path(stdout_file).write_text(out.getvalue(), encoding="utf-8")
    return code, err.getvalue(), out.getvalue()


def run_tour(workdir: Path):
    """Run every step in `workdir`, yielding each step's result as it finishes."""
    workdir.mkdir(parents=True, exist_ok=True)
    for folder in ("experiments", "hw"):
        shutil.copytree(ROOT / folder, workdir / folder, dirs_exist_ok=True)
    os.chdir(workdir)
    sys.path.insert(0, str(ROOT / "tests"))
    from hw_fixtures import fresh_host

    host = fresh_host()
    fields: dict[str, str] = {"host": host}
    emulator = None
    try:
        for step in TOUR:
            fields["fresh"] = fresh_host()
            argv = step.argv.format(**fields).split()
            if argv[:2] == ["hw", "emulate"]:
                emulator = subprocess.Popen(
                    [sys.executable, "-m", "v2f.cli", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
                )
                line = emulator.stdout.readline()
                ready = json.loads(line) if line.startswith("{") else {}
                code = 0 if ready.get("ready") else emulator.wait(timeout=30)
                stderr, stdout = ("", "") if code == 0 else (emulator.stderr.read(), emulator.stdout.read())
                config = ready.get("config", "")
                fields |= {"config": config, "loadcell": ready.get("loadcell", "")}
                if config:
                    fields["gripper"] = _gripper_url(Path(config))
            else:
                code, stderr, stdout = _run_in_process(argv, step.stdout)
            yield {
                "readme": step.readme,
                "argv": argv,
                "code": code,
                "ok": step.ok,
                "stderr": stderr[-2000:],
                "stdout": stdout[-2000:],
            }
    finally:
        if emulator is not None:
            emulator.terminate()
            emulator.wait(timeout=10)


def _gripper_url(config: Path) -> str:
    import tomllib

    return tomllib.loads(config.read_text(encoding="utf-8"))["gripper"]["url"]


if __name__ == "__main__":
    for result in run_tour(Path(sys.argv[1]).resolve()):
        print(json.dumps(result), flush=True)
