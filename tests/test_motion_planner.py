"""The motions ruckig generates (`v2f.robot.planner`), checked by finite differences of the sampled targets: every
limit they state holds, joint moves stay on their line, lines slow where told."""

from __future__ import annotations

import numpy as np
import pytest

from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.planner import JERK_RAMP_S, joint_trajectory, linear_trajectory, path_fractions
from v2f.robot.ur10e import HOME_Q, solve_ik, tool_pose

DT = 0.002


def _derivatives(samples: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Speeds and accelerations per tick of a motion that starts at rest at `start`."""
    path = np.vstack([start, start, samples, samples[-1]])  # at rest before and after
    velocity = np.diff(path, axis=0) / DT
    return velocity, np.diff(velocity, axis=0) / DT


def _tcp(q: np.ndarray) -> np.ndarray:
    return tool_pose(q, TOOL_OFFSET_M)[:3, 3]


def test_a_joint_move_runs_rest_to_rest_within_its_limits_on_a_straight_joint_line():
    q0 = np.asarray(HOME_Q, float)
    q1 = q0 + np.array([0.4, -0.3, 0.5, 0.2, -0.6, 0.9])
    qs = joint_trajectory(q0, q1, 1.0, 2.0, DT)
    np.testing.assert_allclose(qs[-1], q1, atol=1e-12)
    velocity, accel = _derivatives(qs, q0)
    assert np.abs(velocity).max() <= 1.0 + 1e-9
    assert np.abs(accel).max() <= 2.0 * (1 + 1e-6)
    # Phase-synchronised: every joint covers the same fraction of its distance at every tick (a movej).
    fractions = (qs - q0) / (q1 - q0)
    np.testing.assert_allclose(fractions, fractions[:, :1].repeat(6, axis=1), atol=1e-9)
    # Jerk-limited: the acceleration builds up over JERK_RAMP_S, not in one tick.
    assert np.abs(np.diff(accel, axis=0)).max() / DT <= 2.0 / JERK_RAMP_S * (1 + 1e-3)


def test_a_joint_move_slows_until_its_tcp_keeps_the_speed_limit():
    q0 = np.asarray(HOME_Q, float)
    q1 = q0 + np.array([0.6, -0.3, 0.4, 0.0, 0.3, 0.0])
    free = joint_trajectory(q0, q1, 1.0, 2.0, DT)
    limited = joint_trajectory(q0, q1, 1.0, 2.0, DT, _tcp, 0.25)
    tcp_speed = lambda qs: np.linalg.norm(np.diff([_tcp(q) for q in np.vstack([q0, qs])], axis=0), axis=1) / DT  # noqa: E731
    assert tcp_speed(free).max() > 0.3  # the unlimited move would break the limit
    assert tcp_speed(limited).max() <= 0.25 * 1.01  # measured every tick, against the planner's 10 ms grid
    np.testing.assert_allclose(limited[-1], q1, atol=1e-12)


def test_path_fractions_slow_for_the_last_segment_without_stopping():
    distance = 0.08
    fractions = path_fractions(distance, [(0.5, 0.25), (1.0, 0.08)], 1.0, DT)
    assert fractions[-1] == 1.0 and np.all(np.diff(fractions) >= -1e-15)
    speed = np.diff(np.concatenate([[0.0], fractions])) * distance / DT
    assert speed.max() <= 0.25 + 1e-9
    after = fractions[:-1] >= 0.5
    assert speed[1:][after].max() <= 0.08 + 1e-9  # from the segment's start on, at most its speed
    assert speed[1:][after][: len(after) // 4].min() > 0.01  # not a stop at the segment's start


def test_a_line_slows_where_a_joint_would_pass_its_speed_limit():
    q0 = np.asarray(HOME_Q, float)
    start = tool_pose(q0, TOOL_OFFSET_M)
    goal = start.copy()
    goal[:3, 3] += [0.12, 0.08, -0.05]
    yaw = 1.2  # the wrist turns while the TCP moves: the joint limit binds before the TCP's
    goal[:3, :3] = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]) @ start[:3, :3]
    ik = lambda pose, seed: solve_ik(pose, seed, tool_offset_m=TOOL_OFFSET_M)  # noqa: E731
    free = linear_trajectory(q0, start, goal, 0.25, 1.0, DT, ik)
    limited = linear_trajectory(q0, start, goal, 0.25, 1.0, DT, ik, joint_speed_rad_s=1.0)
    peak = lambda qs: np.abs(np.diff(np.vstack([q0, qs]), axis=0)).max() / DT  # noqa: E731
    assert peak(free) > 1.0 >= peak(limited)
    np.testing.assert_allclose(tool_pose(limited[-1], TOOL_OFFSET_M), goal, atol=1e-9)
    with pytest.raises(ValueError, match=r"no (line|motion)"):
        linear_trajectory(q0, start, goal, 0.25, 1.0, DT, ik, joint_speed_rad_s=1e-9)
