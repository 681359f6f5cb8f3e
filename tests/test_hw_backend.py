"""The hardware backend end to end against the twin-backed emulators (`v2f hw emulate`): the backend contract,
`v2f hw probe`, and dry runs of `v2f run --backend hw` that place a date or end in a safe stop."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys

import pytest
from backend_contract import ALL_CHECKS
from hw_fixtures import check_contract, fresh_host, loosest

from v2f.cli import main
from v2f.hw.config import load_hw_config

pytest.importorskip("rtde_control")
pytestmark = pytest.mark.slow  # the twin-backed workcell emulator in a subprocess
DRY_RUN = ["run", "--backend", "hw", "--emulate", "--emulator-host"]  # then the host
HANDOFF = ["handoff", "--config", "hw/example.toml"]


@contextlib.contextmanager
def workcell(directory, host):
    command = [sys.executable, "-m", "v2f.cli", "hw", "emulate", "--cultivar", "Barhi", "--seed", "1"]
    process = subprocess.Popen([*command, "--dir", str(directory), "--host", host], stdout=subprocess.PIPE, text=True)
    try:
        ready = json.loads(process.stdout.readline())
        yield ready
    finally:
        process.terminate()
        process.wait(timeout=10)


@pytest.fixture(scope="module")
def emulated(tmp_path_factory):
    host = fresh_host()
    with workcell(tmp_path_factory.mktemp("cell"), host) as ready:
        yield ready, host


@pytest.mark.parametrize("check", ALL_CHECKS, ids=[c.__name__ for c in ALL_CHECKS])
def test_emulated_hw_backend_honours_the_contract(emulated, check):
    ready, _ = emulated
    check_contract(load_hw_config(ready["config"]), check)


def test_probe_reports_each_device_and_names_a_missing_one(emulated, capsys):
    ready, host = emulated
    config = load_hw_config(ready["config"])
    devices = ["--robot-host", host, "--gripper", config.gripper.url, "--loadcell", config.loadcell.url]
    assert main(["hw", "probe", *devices]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["arm"]["ok"] and report["arm"]["dashboard"]["robotmode"] == "Robotmode: RUNNING"
    assert report["gripper"]["ok"] and report["load_cell"]["ok"]
    assert main(["hw", "probe", "--gripper", f"rtu://{ready['gripper_rtu']}"]) == 0
    capsys.readouterr()
    assert main(["hw", "probe", "--robot-host", fresh_host(), "--loadcell", "/dev/v2f-no-such-port"]) == 1
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert not report["arm"]["ok"] and "cannot connect" in report["arm"]["error"]
    assert "v2f: error: load cell /dev/v2f-no-such-port: cannot open" in captured.err


# `v2f` in a fresh interpreter, as a user runs it, noting every module loaded while the arm's program runs: a
# loading library holds the interpreter, and past the RTDE watchdog's 100 ms the controller stops the program.
LOADED_WHILE_CONNECTED = """
import importlib.abc, json, sys
from v2f.hw.ur_arm import URArm
loaded, connected = [], []
class Note(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if connected:
            loaded.append(name)
sys.meta_path.insert(0, Note())
connect, disconnect = URArm.connect, URArm.disconnect
URArm.connect = lambda arm: (connect(arm), connected.append(True))
URArm.disconnect = lambda arm: (connected.clear(), disconnect(arm))
from v2f.cli import main
status = main(sys.argv[1:])
print(json.dumps(loaded))
sys.exit(status)
"""


def test_a_dry_run_against_the_emulators_places_the_date(small_model_dir, tmp_path):
    # A Dried Sagai: most Normal ones are refused from a camera's sizes alone (tests/test_episode.py).
    out = tmp_path / "dry"
    files = ["--out", str(out), "--model", str(small_model_dir)]
    command = [*DRY_RUN, fresh_host(), "--cultivar", "Sagai", "--hydration", "Dried", *files]
    run = subprocess.run([sys.executable, "-c", LOADED_WHILE_CONNECTED, *command], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    assert json.loads(run.stdout.splitlines()[-1]) == []
    result = json.loads((out / "result.json").read_text())
    log = result["log"]
    assert log["outcome"] == "placed" and result["safety"] == []
    # The twin behind the emulators agrees: the date lies on the place stand, squeezed to about the force the load
    # cell held it at, which the default's in-hand bound may have set below the camera's set-point.
    assert result["emulator"]["fruit_on_place_stand"]
    assert result["emulator"]["peak_force_n"] == pytest.approx(log["hold_force_n"], rel=0.25)
    assert log["rescan"] is not None
    # Before the tare the load cell weighed its own pad, as the twin's force sensor carries it.
    (weighed,) = [e for e in log["events"] if "weighs its pad" in e]
    assert float(weighed.split(" at ")[1].split(" g")[0]) == pytest.approx(10.0, rel=0.1)


@pytest.mark.parametrize("toward", [0.0, 1e9], ids=["lowest", "highest"])
def test_a_dry_run_at_a_loosest_load_cell_scale_stops_at_connect_with_nothing_written(
    small_model_dir, tmp_path, toward
):
    # The loosest scale the config accepts: only the weighing at connect can tell that it is wrong.
    scale = loosest("loadcell.scale", toward)
    out = tmp_path / "scale"
    files = ["--out", str(out), "--model", str(small_model_dir)]
    command = [sys.executable, "-m", "v2f.cli", *DRY_RUN, fresh_host(), "--cultivar", "Ajwa", *files]
    run = subprocess.run([*command, "--set", f"loadcell.scale={scale}"], capture_output=True, text=True)
    assert run.returncode == 3 and run.stdout == ""
    (line,) = run.stderr.splitlines()
    assert line.startswith("v2f: device fault: load cell: scale check failed: the load cell weighs its pad at ")
    assert float(line.split(" at ")[1].split(" g")[0]) == pytest.approx(10.0 * scale, rel=0.1)  # of the pad's 10 g
    assert not out.exists()


def test_a_dry_run_with_a_low_force_limit_ends_in_a_safe_stop(small_model_dir, tmp_path):
    out = tmp_path / "limit"
    files = ["--out", str(out), "--model", str(small_model_dir)]
    assert main([*DRY_RUN, fresh_host(), "--cultivar", "Ajwa", *files, "--set", "safety.max_force_n=0.2"]) == 1
    result = json.loads((out / "result.json").read_text())
    assert result["log"]["outcome"] == "aborted"
    assert result["log"]["reason"].startswith("load cell: over-force")
    (record,) = result["safety"]
    assert record["actions"] == ["arm stop sent", "gripper open sent"]
    # Nothing was lifted: the date is still on the pick stand.
    assert not result["emulator"]["fruit_on_place_stand"]


def test_handoff_checks_the_example_cell_runs_the_twin_then_the_emulated_cell(small_model_dir, tmp_path, capsys):
    out = tmp_path / "handoff"
    files = ["--out", str(out), "--model", str(small_model_dir)]
    cell = ["--cultivar", "Barhi", "--run-hw", "--emulate", "--emulator-host", fresh_host()]
    assert main([*HANDOFF, *files, *cell]) == 0
    report = json.loads((out / "handoff.json").read_text())
    assert [r["check"] for r in report["checks"] if not r["ok"]] == []
    assert report["twin"]["success"] and (out / "twin" / "states.npz").is_file()
    assert report["hw"]["outcome"] == "placed" and report["hw"]["agrees_with_twin"]


def test_handoff_names_what_disagrees_and_bad_hw_options_fail_cleanly(tmp_path, capsys):
    disagreeing = ["--set", "robot.tcp_offset_m=0,0,0.2", "--set", "scene.camera_fx=400"]
    assert main([*HANDOFF, "--out", str(tmp_path / "h"), *disagreeing]) == 1  # a verdict, with its report
    captured = capsys.readouterr()
    assert "FAIL  TCP offset (m)" in captured.out and "FAIL  camera intrinsics" in captured.out
    assert "the twin and the cell disagree" in captured.out
    report = json.loads((tmp_path / "h" / "handoff.json").read_text())
    assert report["twin"] is None and not all(row["ok"] for row in report["checks"])
    assert main(["run", "--backend", "hw", "--out", str(tmp_path / "r")]) == 2
    assert "--backend hw: give the cell's --config" in capsys.readouterr().err
    assert main(["hw", "probe"]) == 2
    assert "name at least one device" in capsys.readouterr().err
    run = ["run", "--backend", "hw", "--config", "hw/example.toml", "--out", str(tmp_path / "r")]
    assert main([*run, "--set", "gripper.url=http://x"]) == 2
    assert "[gripper]: url must be socket://HOST:PORT or rtu:///dev/PORT" in capsys.readouterr().err
