"""A campaign stopped by SIGTERM or SIGKILL to its main process leaves no worker and no resource tracker behind, and
resumes to the full result set (issue #16, defect 7)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from v2f.campaign.runner import RESULTS, read_results

CONFIG = """[campaign]
name = "signals"
seed = 4
cultivars = ["Barhi"]
hydrations = ["Normal"]
fruits_per_cell = 1
safety_factors = [0.6, 0.9]
"""


def children(pid: int) -> list[int]:
    """Live (not zombie) processes whose parent is `pid`, from /proc."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            state, ppid = stat.rsplit(")", 1)[1].split()[:2]
            if int(ppid) == pid and state != "Z":
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_for(predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}


def campaign_command(tmp_path: Path, out: Path) -> list[str]:
    config = tmp_path / "signals.toml"
    config.write_text(CONFIG)
    return [sys.executable, "-m", "v2f.cli", "campaign", "--config", str(config), "--out", str(out), "--workers", "2"]


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_stopped_campaign_leaves_no_process_and_resumes(signum, small_model_dir, tmp_path, request):
    out = tmp_path / "run"
    shutil.copytree(small_model_dir, out / "model")
    process = subprocess.Popen(campaign_command(tmp_path, out), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                               text=True, env=ENV)  # fmt: skip
    spawned: list[int] = []
    try:
        # Two workers and the resource tracker, then a moment for the workers to be inside a rollout.
        assert wait_for(lambda: len(children(process.pid)) >= 3, 120), "the pool never started"
        time.sleep(2.0)
        spawned = children(process.pid)
        process.send_signal(signum)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        request.addfinalizer(lambda: [os.kill(pid, signal.SIGKILL) for pid in spawned if alive(pid)])
    if signum == signal.SIGTERM:
        assert process.returncode == 143  # 128 + SIGTERM, as a shell reports it
        assert "Traceback" not in stderr and stderr.strip().splitlines()[-1] == "v2f: terminated", stderr
    survivors = lambda: [pid for pid in spawned if alive(pid)]  # noqa: E731
    assert wait_for(lambda: not survivors(), 10), f"still running: {survivors()}"
    done_before = len(read_results(out / RESULTS))
    assert done_before < 2
    resumed = subprocess.run(campaign_command(tmp_path, out), capture_output=True, text=True, timeout=600, env=ENV)
    assert resumed.returncode == 0, resumed.stderr
    rows = read_results(out / RESULTS)
    assert len(rows) == 2 and len({r["rollout_id"] for r in rows}) == 2
