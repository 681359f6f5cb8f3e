"""UR10e kinematics: the closed-form IK against the DH forward kinematics (random reachable poses, the wrist and
shoulder singularities, unreachable poses), and the linear planner's straight line."""

from __future__ import annotations

import numpy as np
import pytest

from v2f.robot.ur10e import DH_D, HOME_Q, dh_forward_kinematics, ik_solutions, solve_ik, tool_pose

OFFSET = np.array([0.0, 0.0, 0.156])


def _residual(q: np.ndarray, target: np.ndarray, offset=OFFSET) -> float:
    return float(np.abs(tool_pose(q, offset) - target).max())


@pytest.mark.parametrize("seed", range(5))
def test_every_closed_form_branch_reaches_a_random_pose_to_rounding(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        q_true = rng.uniform(-np.pi, np.pi, 6)
        target = dh_forward_kinematics(q_true)
        solutions = ik_solutions(target, q_true[5])
        assert solutions, q_true
        for solution in solutions:
            assert np.abs(dh_forward_kinematics(solution) - target).max() < 1e-9
        # The pose's own joints are among the branches.
        assert min(np.abs(np.angle(np.exp(1j * (np.array(s) - q_true)))).max() for s in solutions) < 1e-9


@pytest.mark.parametrize("seed", range(5))
def test_solve_ik_returns_the_branch_nearest_the_seed(seed):
    rng = np.random.default_rng(seed)
    q_true = np.array([0.0, -1.5, 1.5, -1.5, -1.5, 0.0]) + rng.uniform(-0.4, 0.4, 6)
    target = tool_pose(q_true, OFFSET)
    q = solve_ik(target, q_true + rng.uniform(-0.2, 0.2, 6), tool_offset_m=OFFSET)
    assert np.abs(q - q_true).max() < 1e-9
    assert _residual(q, target) < 1e-9


def test_solve_ik_keeps_a_seed_beyond_a_half_turn_on_its_own_turn():
    q_true = np.array(HOME_Q) + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2 * np.pi - 0.3])  # wrist 3 past +pi
    q = solve_ik(tool_pose(q_true, OFFSET), q_true, tool_offset_m=OFFSET)
    assert np.abs(q - q_true).max() < 1e-9


def test_the_wrist_singularity_keeps_the_seeds_wrist_3_and_still_reaches_the_pose():
    q_true = np.array([0.3, -1.2, 1.4, -0.5, 0.0, 0.7])  # joint 5 at zero: joints 4 and 6 share an axis
    target = tool_pose(q_true, OFFSET)
    q = solve_ik(target, q_true + 0.05, tool_offset_m=OFFSET)
    assert _residual(q, target) < 1e-9
    assert q[5] == pytest.approx(q_true[5] + 0.05)


def test_the_shoulder_singularity_reaches_the_pose():
    # The wrist centre on the cylinder of radius d4 about the base axis: the two shoulder branches meet.
    q_true = np.array([0.2, -1.0, 1.2, -1.0, 1.1, 0.4])
    flange = dh_forward_kinematics(q_true)
    wrist = flange[:3, 3] - DH_D[5] * flange[:3, 2]
    radius = np.hypot(wrist[0], wrist[1])
    target = flange.copy()
    target[:2, 3] += wrist[:2] * (DH_D[3] / radius - 1.0)  # slide the wrist centre onto the cylinder
    q = solve_ik(target, q_true)
    assert _residual(q, target, (0.0, 0.0, 0.0)) < 1e-9


@pytest.mark.parametrize(
    "position",
    [(3.0, 0.0, 0.5), (0.0, 0.0, 2.5), (0.0, 0.05, 0.3)],  # beyond the reach, above it, inside the shoulder cylinder
)
def test_an_unreachable_pose_is_refused_in_one_line(position):
    target = np.eye(4)
    target[:3, 3] = position
    with pytest.raises(ValueError, match="out of reach"):
        solve_ik(target, np.zeros(6))


def test_a_pose_that_is_not_finite_is_refused():
    target = np.eye(4)
    target[0, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        solve_ik(target, np.zeros(6))


def test_linear_trajectory_keeps_the_tcp_on_the_straight_line():
    from v2f.robot.planner import ik_knots, linear_trajectory

    q0 = np.asarray(HOME_Q, float)
    start = dh_forward_kinematics(q0)
    goal = start.copy()
    goal[:3, 3] += [0.05, -0.03, 0.02]
    qs = linear_trajectory(q0, start, goal, 0.1, 0.5, 0.002, lambda pose, seed: solve_ik(pose, seed))
    line = goal[:3, 3] - start[:3, 3]
    for q in qs[ik_knots(len(qs))]:  # where IK was solved
        offset = dh_forward_kinematics(q)[:3, 3] - start[:3, 3]
        assert np.linalg.norm(np.cross(offset, line)) / np.linalg.norm(line) < 1e-9
        assert np.allclose(dh_forward_kinematics(q)[:3, :3], start[:3, :3], atol=1e-9)
    assert np.allclose(dh_forward_kinematics(qs[-1])[:3, 3], goal[:3, 3], atol=1e-9)
