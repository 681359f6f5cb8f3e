"""Recorded episodes and their LeRobot export, checked by lerobot's own `LeRobotDataset` (lerobot 0.4.4, installed
apart from the project by scripts/ensure-lerobot.sh, since it pins an older torch) against the run directories."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from v2f.cli import main
from v2f.control.motion import move_joints
from v2f.control.recorder import (
    ACTION_NAMES,
    GOAL_NAMES,
    IMAGE_SIZE,
    STATE_NAMES,
    EpisodeRecorder,
    RecorderConfig,
    load_recording,
)
from v2f.errors import InputError
from v2f.robot.command import GripperRequest
from v2f.sim.backend import SimWorld, sim_robot
from v2f.sim.config import SceneConfig
from v2f.sim.snapshot import make_twin

LEROBOT_SITE = Path(sys.prefix) / "lerobot-site"
LOADER = """
import json, sys
import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("v2f/export", root=sys.argv[1])
picks = [int(i) for i in sys.argv[2:]]
items = [ds[i] for i in picks]
print(json.dumps({
    "episodes": ds.num_episodes, "frames": ds.num_frames, "fps": ds.fps,
    "lengths": [int(x) for x in ds.meta.episodes["length"]],
    "state": [list(i["observation.state"].shape) for i in items],
    "goal": [i["observation.environment_state"].tolist() for i in items],
    "action": [i["action"].tolist() for i in items],
    "episode_index": [int(i["episode_index"]) for i in items],
    "image": [
        (i["observation.images.left"].numpy().transpose(1, 2, 0) * 255).round().tolist()
        for i in items if "observation.images.left" in i
    ],
}))
"""


def _record(directory: Path, seed: int, moves: int, camera_hz: float = 5.0) -> Path:
    """A short episode on the sim backend: joint moves and gripper requests, recorded."""
    twin = make_twin(SceneConfig(), "Ajwa", "Normal", seed)
    robot = sim_robot(SimWorld(twin, seed=seed))
    goal = np.arange(len(GOAL_NAMES), dtype=float) + seed  # a perceived fruit, per recording
    recorder = EpisodeRecorder(robot, RecorderConfig(rate_hz=25.0, camera_hz=camera_hz), lambda: goal)
    robot.connect()
    start = robot.arm.observe().q
    for k in range(moves):
        robot.send_action(robot.hold(GripperRequest(40 * (k + 1) % 200)))
        move_joints(robot, start + 0.1 * (k % 2) * np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]), 1.0, 2.0)
    robot.disconnect()
    directory.mkdir(parents=True)
    checks = {"outcome": "placed", "reason": "", "success": True}
    episode = {"backend": "sim", "policy": "v2f", "cultivar": "Ajwa", "hydration": "Normal", "seed": seed}
    recorder.save(directory, {**episode, "outcome": "placed", "checks": checks})
    return directory


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    return [_record(root / "a", 1, 2), _record(root / "b", 2, 3)]


def _load_with_lerobot(dataset: Path, picks: list[int]) -> dict:
    if not (LEROBOT_SITE / "lerobot").is_dir():
        pytest.fail(f"lerobot's loader is not installed in {LEROBOT_SITE}: run make setup (scripts/ensure-lerobot.sh)")
    env = os.environ | {"PYTHONPATH": str(LEROBOT_SITE), "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
    done = subprocess.run(
        [sys.executable, "-c", LOADER, str(dataset), *map(str, picks)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_recorder_samples_observations_and_sent_commands_at_its_rates(runs):
    recording = load_recording(runs[0])
    assert recording.state.shape[1] == len(STATE_NAMES) and recording.action.shape[1] == len(ACTION_NAMES)
    assert np.allclose(np.diff(recording.time_s), 1 / 25, atol=2e-3)  # 25 Hz on a 2 ms control tick
    # The camera at 5 Hz: every fifth frame has a new image.
    assert len(recording.images) == pytest.approx(len(recording.time_s) / 5, abs=1)
    assert recording.images.shape[1:] == (*IMAGE_SIZE, 3)
    # The commands are what was sent: the arm follows them (joints within the servo lag of their targets).
    assert np.abs(recording.state[:, :6] - recording.action[:, :6]).max() < 0.05  # 1 rad/s: ~30 mrad of lag
    assert set(np.unique(recording.action[:, 6])) <= {40.0, 80.0}
    assert np.all(recording.goal == np.arange(len(GOAL_NAMES)) + 1)  # every frame carries the episode's goal


def test_lerobots_loader_reads_the_export_frame_for_frame(runs, tmp_path, capsys):
    out = tmp_path / "dataset"
    assert main(["export", "lerobot", *map(str, runs), "--out", str(out)]) == 0
    recordings = [load_recording(r) for r in runs]
    lengths = [len(r.time_s) for r in recordings]
    last = sum(lengths) - 1
    loaded = _load_with_lerobot(out, [0, lengths[0] + 7, last])
    assert loaded["episodes"] == 2 and loaded["frames"] == sum(lengths) and loaded["fps"] == 25
    assert loaded["lengths"] == lengths and loaded["episode_index"] == [0, 1, 1]
    assert loaded["state"] == [[len(STATE_NAMES)]] * 3
    assert np.allclose(loaded["goal"], [recordings[0].goal[0], recordings[1].goal[7], recordings[1].goal[-1]])
    expected_actions = [recordings[0].action[0], recordings[1].action[7], recordings[1].action[-1]]
    assert np.allclose(loaded["action"], expected_actions, atol=1e-6)
    # One decoded frame against the run directory's image (H.264 is lossy: a few levels on average).
    second = recordings[1]
    expected = second.images[second.image_index[7]].astype(float)
    assert np.abs(np.asarray(loaded["image"][1]) - expected).mean() < 4.0


def test_recordings_without_camera_frames_export_without_the_video(runs, tmp_path, capsys):
    blind = _record(tmp_path / "blind", 3, 1, camera_hz=0.0)  # the cell's recordings: no frames in the servo loop
    assert len(load_recording(blind).images) == 0
    out = tmp_path / "dataset"
    assert main(["export", "lerobot", str(blind), "--out", str(out)]) == 0
    loaded = _load_with_lerobot(out, [0])
    assert loaded["frames"] == len(load_recording(blind).time_s) and loaded["image"] == []
    assert not (out / "videos").exists()
    # Mixed with recordings that have frames, the export says which lack them.
    assert main(["export", "lerobot", str(runs[0]), str(blind), "--out", str(tmp_path / "mixed")]) == 2
    assert "recorded no camera frames" in capsys.readouterr().err


@pytest.mark.parametrize(
    "damage", ["missing", "truncated", "shapes", "float index", "float images", "int16 images", "2-D times"]
)
def test_a_bad_recording_is_refused_with_one_line_leaving_nothing(runs, tmp_path, capsys, damage):
    bad = tmp_path / "bad"
    bad.mkdir()
    for name in ("recording.json", "recording.npz"):
        (bad / name).write_bytes((runs[0] / name).read_bytes())
    if damage == "missing":
        (bad / "recording.npz").unlink()
    elif damage == "truncated":
        (bad / "recording.npz").write_bytes((bad / "recording.npz").read_bytes()[:200])
    elif damage != "shapes":  # well-formed arrays of the wrong type
        with np.load(bad / "recording.npz") as data:
            arrays = {k: data[k] for k in data.files}
        if damage == "float index":
            arrays["image_index"] = arrays["image_index"].astype(float) + 0.5
        elif damage == "float images":
            arrays["images"] = arrays["images"].astype(float) / 255
        elif damage == "int16 images":
            arrays["images"] = arrays["images"].astype(np.int16)
        else:
            arrays["time_s"] = arrays["time_s"][:, None]
        np.savez(bad / "recording.npz", **arrays)
    else:
        meta = json.loads((bad / "recording.json").read_text())
        meta["format"] = "v2f-recording/99"
        (bad / "recording.json").write_text(json.dumps(meta))
    out = tmp_path / "never"
    assert main(["export", "lerobot", str(runs[0]), str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert str(bad) in err and len(err.splitlines()) == 1 and not out.exists()
    with pytest.raises(InputError):
        load_recording(bad)


def test_a_campaign_directory_exports_its_recorded_rollouts_and_leaves_out_refused_ones(runs, tmp_path, capsys):
    campaign = tmp_path / "campaign"
    (campaign / "rollouts").mkdir(parents=True)
    (campaign / "campaign.json").write_text("{}")
    for name, run in (("a-000", runs[0]), ("b-000", runs[1])):
        (campaign / "rollouts" / name).symlink_to(run.resolve(), target_is_directory=True)
    refused = campaign / "rollouts" / "c-000"
    refused.mkdir()
    (refused / "run.json").write_text("{}")  # a refused fruit: a run directory without a recording
    out = tmp_path / "dataset"
    assert main(["export", "lerobot", str(campaign), "--out", str(out)]) == 0
    assert "2 episodes" in capsys.readouterr().out
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 2 and info["v2f_left_out"] == 1


def test_recording_an_episode_changes_nothing_the_controller_sees(small_model):
    """The recorder reads every device at 25 Hz and renders the camera: the episode stays bit for bit the same."""
    from v2f.control.episode import EpisodeConfig, run_episode

    model, metadata = small_model
    config = EpisodeConfig("Barhi", "Normal", 4)
    plain = run_episode(config, model, metadata, rescan_deformed=False)
    recorded = run_episode(config, model, metadata, rescan_deformed=False, record=RecorderConfig())
    assert len(recorded.recorder) > 100 and plain.log.force_trace == recorded.log.force_trace
    assert np.array_equal(plain.world.samples[-1].state, recorded.world.samples[-1].state)
    assert recorded.log.outcome == "placed" and recorded.checks.success == plain.checks.success
