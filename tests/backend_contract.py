"""The contract every backend honours (sim here; the emulated hardware backend reuses it)."""

from __future__ import annotations

import numpy as np

from v2f.control.motion import move_joints, move_linear
from v2f.robot.command import GripperRequest, StepCommand
from v2f.robot.interfaces import ArmState, ForceReading, GripperState, Robot, StereoImage
from v2f.robot.ur10e import dh_forward_kinematics


def check_connect_and_observe(robot: Robot) -> None:
    robot.connect()
    arm = robot.arm.observe()
    assert isinstance(arm, ArmState) and arm.q.shape == (6,) and arm.tcp_pose.shape == (4, 4)
    assert np.allclose(arm.tcp_pose[:3, :3] @ arm.tcp_pose[:3, :3].T, np.eye(3), atol=1e-6)
    gripper = robot.gripper.observe()
    assert isinstance(gripper, GripperState) and 0 <= gripper.position <= 255 and gripper.fault == 0
    reading = robot.load_cell.observe()
    assert isinstance(reading, ForceReading) and np.isfinite(reading.force_n)
    frame = robot.camera.observe()
    assert isinstance(frame, StereoImage)
    k = frame.intrinsics
    assert frame.left.shape == (k.height, k.width, 3) and frame.right.shape == frame.left.shape
    assert frame.left.dtype == np.uint8


def check_time_advances(robot: Robot) -> None:
    t0, seen = robot.clock.now(), robot.arm.observe().timestamp_s
    robot.clock.sleep(0.05)
    assert robot.clock.now() >= t0 + 0.05 - 1e-9
    assert robot.arm.observe().timestamp_s > seen  # a newer state (its own clock: sim time, or the host's)


def check_arm_moves(robot: Robot) -> None:
    start = robot.arm.observe()
    target_q = start.q + np.array([0.05, -0.05, 0.05, 0.05, -0.05, 0.1])
    assert move_joints(robot, target_q, 1.0, 2.0)
    assert np.allclose(robot.arm.observe().q, target_q, atol=3e-3)
    pose = robot.arm.observe().tcp_pose.copy()
    pose[:3, 3] += [0.02, -0.01, 0.03]
    assert move_linear(robot, pose, 0.1, 0.5)
    reached = robot.arm.observe().tcp_pose
    assert np.linalg.norm(reached[:3, 3] - pose[:3, 3]) < 1.5e-3
    # The reported TCP is the DH flange plus the tool offset: the controller's kinematics, not the simulator's.
    flange = dh_forward_kinematics(robot.arm.observe().q)
    assert np.linalg.norm(flange[:3, 3] + flange[:3, 2] * 0.156 - reached[:3, 3]) < 1.5e-3


def _wait_at_target(robot: Robot, timeout_s: float = 3.0):
    deadline = robot.clock.now() + timeout_s
    while robot.clock.now() < deadline and robot.gripper.observe().object_status != 3:
        robot.clock.sleep(0.02)
    return robot.gripper.observe()


def check_gripper_and_load_cell(robot: Robot) -> None:
    robot.gripper.move(100, 255, 0)
    state = _wait_at_target(robot)
    assert state.object_status == 3 and abs(state.position - 100) <= 2
    robot.gripper.move(0, 255, 0)
    # Open and at rest before the tare: a pad still moving loads its cell (a loaded emulator lags the wall clock).
    assert _wait_at_target(robot).object_status == 3
    robot.clock.sleep(0.5)
    robot.load_cell.tare()
    # Readings spread over time: back-to-back calls return one line 50 times, one noise draw (sigma 4 mN), and
    # that single draw alone failed the bound at 2.5 sigma (1 run in ~80, found in CI).
    readings = {}
    while len(readings) < 50:
        reading = robot.load_cell.observe()
        readings[reading.timestamp_s] = reading.force_n
        robot.clock.sleep(0.01)
    assert abs(np.mean(list(readings.values()))) < 0.01  # nothing between the pads after a tare


def check_step_commands_report_what_was_sent(robot: Robot) -> None:
    """A step command is limited, never silently: a joint target beyond the speed limit arrives clamped and says so;
    a gripper request goes out once, not again while it is unchanged."""
    start = robot.arm.observe().q
    period = robot.arm.period_s
    far = start + np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])  # 0.5 rad in one tick: far beyond 120 deg/s
    sent = robot.send_action(StepCommand(far, gripper=GripperRequest(20), dt_s=period))
    assert "speed" in sent.clamps and sent.gripper == GripperRequest(20)
    assert abs(sent.q_target_rad[0] - start[0]) <= np.radians(120.0) * period + 1e-6
    assert np.allclose(sent.q_target_rad[1:], start[1:], atol=1e-5)
    again = robot.send_action(StepCommand(sent.q_target_rad, gripper=GripperRequest(20), dt_s=period))
    assert again.gripper is None and again.clamps == ()
    # Velocity commands integrate over the tick.
    moving = robot.send_action(StepCommand(np.full(6, 0.002), "velocity", dt_s=period))
    assert np.allclose(moving.q_target_rad - again.q_target_rad, 0.002 * period, atol=2e-6) and moving.clamps == ()
    assert move_joints(robot, start, 1.0, 2.0)


ALL_CHECKS = (
    check_connect_and_observe,
    check_time_advances,
    check_arm_moves,
    check_gripper_and_load_cell,
    check_step_commands_report_what_was_sent,
)
