"""The behaviour-cloning policy: keyframes cut from a command stream whose steps are known, a policy trained on
exported twin episodes that places a fruit it never saw, and a policy directory that is hostile until checked."""

from __future__ import annotations

import json

import numpy as np
import pytest
from bc_fixtures import train_bc_policy

from v2f.cli import main
from v2f.control.learned import BCPolicy, keyframes
from v2f.control.motion import tool_pose
from v2f.control.policy import resolve_policy
from v2f.errors import InputError
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.ur10e import HOME_Q, solve_ik

DEMO_SEEDS, HELD_OUT_SEED = (11, 12, 13), 14


def _line(q0: np.ndarray, shift_m: np.ndarray, frames: int) -> np.ndarray:
    """Joint targets that move the TCP along a straight line."""
    start = tool_pose(q0)
    qs, q = [], q0
    for s in np.linspace(0.0, 1.0, frames + 1)[1:]:
        pose = start.copy()
        pose[:3, 3] = start[:3, 3] + s * shift_m
        q = solve_ik(pose, q, tool_offset_m=TOOL_OFFSET_M)
        qs.append(q)
    return np.array(qs)


def test_keyframes_cut_a_command_stream_where_it_changes_what_it_does():
    home = np.asarray(HOME_Q, float)
    bowed = home + np.array([0.6, 0.3, -0.3, 0.2, 0.4, 0.0])  # a joint move: the TCP's path bows off its chord
    joint = home + np.linspace(0.0, 1.0, 30)[1:, None] * (bowed - home)
    line = _line(bowed, np.array([0.0, 0.0, -0.05]), 20)
    hold = lambda q, n: np.repeat(q[None], n, axis=0)  # noqa: E731
    targets = np.concatenate([hold(home, 4), joint, hold(joint[-1], 3), line, hold(line[-1], 10), hold(line[-1], 6)])
    request = np.full(len(targets), 120.0)
    closing = 4 + len(joint) + 3 + len(line) + 2
    request[closing : closing + 8] = np.arange(121, 129)  # one count a frame while the arm holds
    request[closing + 8 :] = 128.0
    request[-3:] = 100.0  # open
    action = np.c_[targets, request]
    state = np.c_[targets, np.zeros((len(targets), 9))]
    steps = keyframes(state, action)
    assert [s.kind for s in steps] == ["joint", "linear", "close", "open", "done"]
    assert np.allclose(steps[0].waypoint, tool_pose(bowed)) and np.allclose(steps[1].waypoint, tool_pose(line[-1]))
    assert steps[2].start == closing - 1 and steps[3].start == len(targets) - 4


@pytest.fixture(scope="module")
def learned(small_model, tmp_path_factory):
    """A policy trained on three recorded twin episodes of V2F, exported as a LeRobot dataset."""
    return train_bc_policy(small_model, tmp_path_factory.mktemp("bc"), DEMO_SEEDS)


def test_a_policy_learned_from_twin_episodes_places_a_fruit_it_never_saw(learned, small_model):
    from v2f.control.episode import EpisodeConfig, run_episode

    model, metadata = small_model
    training = json.loads((learned / "metadata.json").read_text())["training"]
    assert training["episodes"] == 3 and training["kinds_right"] == 1.0
    policy = resolve_policy(f"learned:{learned}")
    result = run_episode(EpisodeConfig("Ajwa", "Normal", HELD_OUT_SEED), model, metadata, policy=policy)
    log, checks = result.log, result.checks
    assert log.outcome == "placed", log.reason
    assert checks.success and not checks.slip and not checks.damage
    # The force is the set-point's: the closing is the controller's, only the steps are learned.
    assert log.hold_force_n == pytest.approx(log.setpoint.F_set_N, rel=0.2)
    assert [e.split("learned step: ")[1] for e in log.events if "learned step" in e][-1] == "done"


@pytest.mark.parametrize("damage", ["metadata", "weights", "format", "link"])
def test_a_tampered_policy_is_refused_before_anything_moves(learned, tmp_path, damage):
    copy = tmp_path / "policy"
    copy.mkdir()
    for name in ("metadata.json", "policy.safetensors"):
        (copy / name).write_bytes((learned / name).read_bytes())
    meta = json.loads((copy / "metadata.json").read_text())
    if damage == "metadata":
        meta["normalisation"]["input_std"][0] = 1e-9
    elif damage == "format":
        meta["format"] = "v2f-bc/0"
    (copy / "metadata.json").write_text(json.dumps(meta))
    if damage == "weights":
        (copy / "policy.safetensors").write_bytes((copy / "policy.safetensors").read_bytes()[:-8] + bytes(8))
    elif damage == "link":  # the very weights, but through a link out of the directory: refused like the model's
        (copy / "policy.safetensors").unlink()
        (copy / "policy.safetensors").symlink_to((learned / "policy.safetensors").resolve())
    with pytest.raises(InputError) as refused:
        BCPolicy(copy)
    assert str(copy) in str(refused.value) and "\n" not in str(refused.value)


def test_a_learned_policy_name_must_name_a_policy_directory(tmp_path):
    with pytest.raises(InputError, match="not a learned policy's directory"):
        resolve_policy(f"learned:{tmp_path / 'missing'}")


@pytest.mark.parametrize("damage", ["narrow actions", "a demonstration that never moves"])
def test_a_dataset_of_the_wrong_shape_is_refused_before_training(learned, tmp_path, capsys, damage):
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq

    data = tmp_path / "data"
    shutil.copytree(learned.parent / "data", data)
    for path in sorted((data / "data").rglob("*.parquet")):
        table = pq.read_table(path)
        actions = table.column("action").to_pylist()
        actions = [row[:3] for row in actions] if damage == "narrow actions" else [actions[0]] * len(actions)
        index = table.schema.get_field_index("action")
        pq.write_table(table.set_column(index, "action", pa.array(actions, pa.list_(pa.float32()))), path)
    capsys.readouterr()
    assert main(["train-bc", str(data), "--epochs", "5", "--out", str(tmp_path / "policy"), "--quiet"]) == 2
    error = capsys.readouterr().err
    assert str(data) in error and error.count("\n") == 1 and not (tmp_path / "policy").exists()
