"""The controller's arm motions on any backend: planned by ruckig as joint targets at the arm's own tick
(`v2f.robot.planner`), sent one tick at a time through `Robot.send_action`, then held until the arm has settled.

The same plan runs on the twin (a 2 ms tick) and on the UR10e (servoJ at the driver's tick), so that a motion
differs between them only by what the servos do with it.
"""

from __future__ import annotations

import numpy as np

from v2f.robot.command import StepCommand
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.interfaces import Robot
from v2f.robot.planner import joint_trajectory, linear_trajectory
from v2f.robot.ur10e import solve_ik
from v2f.robot.ur10e import tool_pose as tool_pose_at

SETTLE_TOLERANCE_RAD = 2e-3
SETTLE_SPEED_RAD_S = 0.01
SETTLE_TIMEOUT_S = 1.0  # without coming SETTLE_PROGRESS_RAD closer
SETTLE_PROGRESS_RAD = 1e-4


def tool_pose(q: np.ndarray) -> np.ndarray:
    """The TCP between the pads (4x4, workcell frame) at joints `q`: what the planners and IK move."""
    return tool_pose_at(q, TOOL_OFFSET_M)


def _start(robot: Robot) -> np.ndarray:
    """Where a new plan starts: the last target sent, or the arm's position before any."""
    return robot.arm.observe().q if robot.last_target is None else robot.last_target.copy()


def follow(robot: Robot, targets: np.ndarray) -> None:
    for q in targets:
        robot.send_action(StepCommand(q, dt_s=robot.arm.period_s))


def settle(robot: Robot, goal: np.ndarray) -> bool:
    """Hold `goal` until the joints are within tolerance of it and at rest; False once they have come no closer for
    the settle timeout. (A safety layer that slows the stream leaves the arm behind the plan: it catches up here.)"""
    hold, stalled, closest = StepCommand(goal, dt_s=robot.arm.period_s), 0.0, np.inf
    while True:
        state = robot.arm.observe()
        error = float(np.abs(state.q - goal).max())
        if error < SETTLE_TOLERANCE_RAD and np.abs(state.qd).max() < SETTLE_SPEED_RAD_S:
            return True
        if error < closest - SETTLE_PROGRESS_RAD:
            closest, stalled = error, 0.0
        elif stalled >= SETTLE_TIMEOUT_S:
            return False
        robot.send_action(hold)
        stalled += hold.dt_s


def move_joints(
    robot: Robot,
    q: np.ndarray,
    speed_rad_s: float,
    accel_rad_s2: float,
    stop: bool = True,
    tcp_speed_m_s: float | None = None,
) -> bool:
    """A joint move (movej) to `q` on one straight line in joint space (`v2f.robot.planner`); False if it does not
    settle. With `tcp_speed_m_s` the move slows until the TCP stays under it. With `stop` False the next move's plan
    starts from this one's last target at once (it starts at rest, so the arm only lags the plan by its tracking
    error): for a move that nothing needs the arm at rest after."""
    targets = joint_trajectory(
        _start(robot),
        q,
        speed_rad_s,
        accel_rad_s2,
        robot.arm.period_s,
        lambda joints: tool_pose(joints)[:3, 3],
        tcp_speed_m_s,
    )
    follow(robot, targets)
    return settle(robot, targets[-1]) if stop else True


def move_linear(
    robot: Robot,
    pose: np.ndarray,
    speed_m_s: float,
    accel_m_s2: float,
    stop: bool = True,
    slow_from: tuple[float, float] | None = None,
    joint_speed_rad_s: float | None = None,
) -> bool:
    """A straight TCP line to `pose` (movel; the orientation on the geodesic); `slow_from` (metres before `pose`,
    speed) slows its last part without a stop, and the line slows where a joint would pass `joint_speed_rad_s`. False
    when a waypoint has no IK or the arm does not settle (`stop` as for `move_joints`)."""
    q0 = _start(robot)
    start = tool_pose(q0)
    try:
        targets = linear_trajectory(
            q0,
            start,
            pose,
            speed_m_s,
            accel_m_s2,
            robot.arm.period_s,
            lambda waypoint, seed: solve_ik(waypoint, seed, tool_offset_m=TOOL_OFFSET_M),
            slow_from,
            joint_speed_rad_s,
        )
    except ValueError:
        return False
    follow(robot, targets)
    return settle(robot, targets[-1]) if stop else True
