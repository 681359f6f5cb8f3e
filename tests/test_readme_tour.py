"""The README's tour is a test: every command it lists is in `readme_tour.TOUR` (and nothing else is), and the whole
tour runs on its normal path at small sizes, inside an empty network namespace where one can be made, so that no
command can reach an address beyond loopback."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest
from readme_tour import ROOT, TOUR, readme_commands


def test_every_command_of_the_readme_tour_is_run_and_nothing_else():
    listed = readme_commands(ROOT / "README.md")
    covered = {step.readme for step in TOUR if step.readme is not None}
    assert len(listed) == len(set(listed)), "the README lists a command twice"
    assert sorted(set(listed) - covered) == [], "README commands the tour does not run"
    assert sorted(covered - set(listed)) == [], "tour steps for commands the README no longer lists"


def _isolated() -> list[str]:
    """A prefix that runs a command in a new network namespace with only loopback up, when this machine allows."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return []
    probe = subprocess.run(["unshare", "-n", "ip", "link", "set", "lo", "up"], capture_output=True)
    return ["unshare", "-n", "sh", "-c", 'ip link set lo up && exec "$@"', "tour"] if probe.returncode == 0 else []


@pytest.mark.slow
def test_the_readme_tour_runs_every_command_on_its_normal_path(tmp_path):
    isolated = _isolated()
    if not isolated and os.environ.get("CI"):
        pytest.fail("CI must run the tour in an empty network namespace (unshare -n)")
    done = subprocess.run(
        [*isolated, sys.executable, str(ROOT / "tests" / "readme_tour.py"), str(tmp_path / "tour")],
        capture_output=True,
        text=True,
        timeout=2400,
    )
    results = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    assert done.returncode == 0 and len(results) == len(TOUR), done.stderr[-3000:]
    failed = [
        f"v2f {' '.join(r['argv'])}: exit {r['code']}: {r['stderr'][-600:]}{r['stdout'][-600:]}"
        for r in results
        if r["code"] not in r["ok"] or "Traceback" in r["stderr"]
    ]
    assert failed == [], "\n".join(failed)
    tour = tmp_path / "tour"
    # What the commands promise, spot-checked where the next command would not notice its absence.
    for path in (
        "runs/render/rgb_left.png",
        "runs/scene/scene.xml",
        "runs/env/episodes.csv",
        "runs/campaign_cells/report.html",
        "runs/demo/table3.csv",
        "models/maskrcnn",
        "runs/cell-1/result.json",
    ):
        assert (tour / path).exists(), path
    assert json.loads((tour / "fruit.json").read_text())
