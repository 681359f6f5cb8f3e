"""The contract every backend honours (sim here; the emulated hardware backend reuses it)."""

from __future__ import annotations

import numpy as np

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
    t0 = robot.clock.now()
    robot.clock.sleep(0.05)
    assert robot.clock.now() >= t0 + 0.05 - 1e-9
    assert robot.arm.observe().timestamp_s >= t0 + 0.05 - 1e-9


def check_arm_moves(robot: Robot) -> None:
    start = robot.arm.observe()
    target_q = start.q + np.array([0.05, -0.05, 0.05, 0.05, -0.05, 0.1])
    assert robot.arm.move_joints(target_q, 1.0, 2.0)
    assert np.allclose(robot.arm.observe().q, target_q, atol=3e-3)
    pose = robot.arm.observe().tcp_pose.copy()
    pose[:3, 3] += [0.02, -0.01, 0.03]
    assert robot.arm.move_linear(pose, 0.1, 0.5)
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
    readings = [robot.load_cell.observe().force_n for _ in range(50)]
    assert abs(np.mean(readings)) < 0.01  # nothing between the pads after a tare


ALL_CHECKS = (check_connect_and_observe, check_time_advances, check_arm_moves, check_gripper_and_load_cell)
