"""UR10e kinematics: the DH Jacobian against finite differences of the DH forward kinematics, and IK round trips."""

from __future__ import annotations

import numpy as np
import pytest

from v2f.robot.ur10e import dh_forward_kinematics, dh_jacobian, solve_ik


def _log_rotation(rot: np.ndarray) -> np.ndarray:
    angle = np.arccos(np.clip((np.trace(rot) - 1) / 2, -1, 1))
    if angle < 1e-12:
        return np.zeros(3)
    return angle / (2 * np.sin(angle)) * np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])


@pytest.mark.parametrize("seed", range(5))
def test_jacobian_matches_finite_differences(seed):
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, 6)
    jac = dh_jacobian(q)
    base = dh_forward_kinematics(q)
    eps = 1e-6
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = eps
        moved = dh_forward_kinematics(q + dq)
        linear = (moved[:3, 3] - base[:3, 3]) / eps
        angular = _log_rotation(moved[:3, :3] @ base[:3, :3].T) / eps
        assert np.allclose(jac[:3, i], linear, atol=1e-5)
        assert np.allclose(jac[3:, i], angular, atol=1e-5)


@pytest.mark.parametrize("seed", range(5))
def test_ik_recovers_reachable_poses(seed):
    rng = np.random.default_rng(seed)
    q_true = np.array([0.0, -1.5, 1.5, -1.5, -1.5, 0.0]) + rng.uniform(-0.4, 0.4, 6)
    offset = np.array([0.0, 0.0, 0.156])
    target = dh_forward_kinematics(q_true)
    target[:3, 3] += target[:3, :3] @ offset
    q = solve_ik(target, q_true + rng.uniform(-0.2, 0.2, 6), tool_offset_m=offset)
    reached = dh_forward_kinematics(q)
    assert np.linalg.norm(reached[:3, 3] + reached[:3, :3] @ offset - target[:3, 3]) < 1e-4
    assert np.linalg.norm(_log_rotation(reached[:3, :3] @ target[:3, :3].T)) < 1e-3


def test_ik_refuses_an_unreachable_pose():
    target = np.eye(4)
    target[:3, 3] = [3.0, 0.0, 0.5]
    with pytest.raises(ValueError, match="did not converge"):
        solve_ik(target, np.zeros(6))


def test_linear_trajectory_keeps_the_tcp_on_the_straight_line():
    from v2f.robot.planner import ik_knots, linear_trajectory
    from v2f.robot.ur10e import HOME_Q

    q0 = np.asarray(HOME_Q, float)
    start = dh_forward_kinematics(q0)
    goal = start.copy()
    goal[:3, 3] += [0.05, -0.03, 0.02]
    qs = linear_trajectory(q0, start, goal, 0.1, 0.5, 0.002, lambda pose, seed: solve_ik(pose, seed))
    line = goal[:3, 3] - start[:3, 3]
    for q in qs[ik_knots(len(qs))]:  # where IK was solved
        offset = dh_forward_kinematics(q)[:3, 3] - start[:3, 3]
        assert np.linalg.norm(np.cross(offset, line)) / np.linalg.norm(line) < 1e-5
        assert np.allclose(dh_forward_kinematics(q)[:3, :3], start[:3, :3], atol=1e-5)
    assert np.allclose(dh_forward_kinematics(qs[-1])[:3, 3], goal[:3, 3], atol=1e-5)
