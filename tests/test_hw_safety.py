"""Fault injection through the safety layer, with the real drivers (ur_rtde, the socket gripper, the serial load
cell) against the emulators: every fault ends in a safe stop with a clear reason and a record."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from hw_fixtures import dashboard, ur_emulator, wait_until

from v2f.control.motion import move_linear
from v2f.hw.backend import WallClock
from v2f.hw.emulators.loadcell import LoadCellEmulator
from v2f.hw.emulators.robotiq_socket import EmulatedGripper, RobotiqSocketEmulator
from v2f.hw.loadcell import SerialLoadCell
from v2f.hw.robotiq_socket import SocketGripper
from v2f.hw.safety import OPEN, SafetyLimits, SafetyStop, safe_robot
from v2f.hw.ur_arm import URArm
from v2f.robot.interfaces import Robot

pytest.importorskip("rtde_control")
pytestmark = pytest.mark.slow  # the UR, gripper and load-cell emulators


class Cell:
    def __init__(self, process, host, gripper_emulator, load_cell_emulator, robot, monitor):
        self.process, self.host = process, host
        self.gripper_emulator, self.load_cell_emulator = gripper_emulator, load_cell_emulator
        self.robot, self.monitor = robot, monitor

    def long_move(self):
        """A 12 cm line at 5 cm/s (about 2.6 s) from the current pose."""
        pose = self.robot.arm.observe().tcp_pose.copy()
        pose[:3, 3] += [0.0, 0.0, 0.12]
        return pose

    def during(self, delay_s: float, action) -> threading.Thread:
        thread = threading.Thread(target=lambda: (time.sleep(delay_s), action()), daemon=True)
        thread.start()
        return thread


@pytest.fixture
def cell():
    with (
        ur_emulator() as (process, host),
        RobotiqSocketEmulator(EmulatedGripper()) as grip,
        LoadCellEmulator(rate_hz=200.0) as load,
    ):
        inner = Robot(
            URArm(host, frequency_hz=125.0, stale_s=0.25),
            SocketGripper("127.0.0.1", grip.port),
            SerialLoadCell(load.url, stale_s=0.25),
            camera=None,
            clock=WallClock(),
        )
        robot, monitor = safe_robot(inner, SafetyLimits(max_force_n=2.0))
        for device in (robot.arm, robot.gripper, robot.load_cell):
            device.connect()
        robot.gripper.activate()
        time.sleep(0.1)
        robot.load_cell.tare()
        yield Cell(process, host, grip.gripper, load, robot, monitor)
        for device in (robot.load_cell, robot.gripper, robot.arm):
            device.disconnect()


NOT_SENT = "arm stop not sent: no live link (the controller's watchdog stops the arm)"


def _assert_safe_stop(cell: Cell, excinfo, device: str, reason: str, arm_action: str = "arm stop sent") -> None:
    assert str(excinfo.value).startswith(f"{device}: ") and reason in str(excinfo.value)
    record = cell.monitor.records[0]
    assert record.device == device and reason in record.reason
    assert record.actions == [arm_action, "gripper open sent"]
    assert cell.gripper_emulator.registers["PRE"] == OPEN
    # Latched: nothing moves again until a new connect().
    with pytest.raises(SafetyStop, match="servo refused: the safety layer tripped"):
        cell.robot.arm.servo(np.zeros(6), cell.robot.arm.period_s)


def test_over_force_during_a_move_opens_the_gripper_and_stops_the_arm(cell):
    target = cell.long_move()
    cell.during(0.4, lambda: setattr(cell.load_cell_emulator, "force_n", 2.5))
    with pytest.raises(SafetyStop) as excinfo:
        move_linear(cell.robot, target, 0.05, 0.5)
    _assert_safe_stop(cell, excinfo, "load cell", "over-force 2.500 N > 2.000 N")
    stopped = cell.robot.arm.inner.observe().tcp_pose[:3, 3]
    time.sleep(0.3)
    after = cell.robot.arm.inner.observe().tcp_pose[:3, 3]
    assert np.linalg.norm(after - stopped) < 1e-3 and after[2] < target[2, 3] - 0.05  # at rest, short of it


def test_a_killed_controller_mid_move_ends_in_a_safe_stop(cell):
    target = cell.long_move()
    cell.during(0.4, cell.process.kill)
    with pytest.raises(SafetyStop) as excinfo:  # how soon after the kill: benchmarks/run.py --only hw
        move_linear(cell.robot, target, 0.05, 0.5)
    _assert_safe_stop(cell, excinfo, "arm", "", arm_action=NOT_SENT)


@pytest.mark.parametrize(
    "fault, reason, arm_action",
    [("freeze", "stale data", NOT_SENT), ("protective_stop", "protective stop", "arm stop sent")],
)
def test_stale_timestamps_or_a_protective_stop_mid_move_end_in_a_safe_stop(cell, fault, reason, arm_action):
    target = cell.long_move()
    cell.during(0.4, lambda: dashboard(cell.host, f"emulate {fault}"))
    with pytest.raises(SafetyStop) as excinfo:
        move_linear(cell.robot, target, 0.05, 0.5)
    _assert_safe_stop(cell, excinfo, "arm", reason, arm_action=arm_action)


def test_load_cell_checksum_errors_are_dropped_until_nothing_good_is_left(cell):
    cell.load_cell_emulator.corrupt_every = 3
    # Counted lines, not a sleep: a loaded machine delivers fewer lines per second, never other lines.
    assert wait_until(lambda: cell.robot.load_cell.inner.bad_lines > 10)
    assert abs(cell.robot.load_cell.observe().force_n) < 0.01  # good lines still arrive
    cell.load_cell_emulator.corrupt_every = 1
    # Good lines already in the pipe may still be read; once they are out, the reading goes stale and trips.
    # The bound only tells a missing trip from a slow one.
    deadline = time.monotonic() + 10.0
    with pytest.raises(SafetyStop) as excinfo:
        while time.monotonic() < deadline:
            cell.robot.load_cell.observe()
            time.sleep(0.02)
    _assert_safe_stop(cell, excinfo, "load cell", "stale data")


def test_a_load_cell_reset_after_the_tare_ends_in_a_safe_stop(cell):
    cell.load_cell_emulator.reset()
    assert wait_until(lambda: cell.robot.load_cell.inner.resets == 1)
    with pytest.raises(SafetyStop) as excinfo:
        cell.robot.load_cell.observe()
    _assert_safe_stop(cell, excinfo, "load cell", "reset since the tare")


@pytest.mark.parametrize("code, name", [(0x08, "over temperature"), (0x0E, "over current")])
def test_gripper_fault_codes_end_in_a_safe_stop(cell, code, name):
    cell.robot.gripper.move(50, 255, 0)
    cell.gripper_emulator.registers["FLT"] = code
    with pytest.raises(SafetyStop) as excinfo:
        cell.robot.gripper.observe()
    assert f"fault 0x{code:02X} ({name})" in str(excinfo.value)
    record = cell.monitor.records[0]
    assert record.device == "gripper" and record.actions == ["arm stop sent", "gripper open sent"]
    with pytest.raises(SafetyStop, match="gripper close refused"):
        cell.robot.gripper.move(120, 0, 0)


def test_clamps_and_the_workspace_apply_before_any_command(cell):
    arm = cell.robot.arm
    pose = arm.observe().tcp_pose.copy()
    pose[:3, 3] += [0.0, 0.0, 0.01]
    start_s = _controller_time_s(cell.host)
    sent = []
    cell.robot.listeners.append(sent.append)
    assert move_linear(cell.robot, pose, 50.0, 50.0)  # asked for 50 m/s and 50 m/s^2
    # Clamped, and said so: speeding up at 1 m/s^2 (2 rad/s^2 at the joints), 10 mm take over 0.1 s on the
    # controller's clock (unclamped, at 50 m/s^2: 0.03 s).
    assert _controller_time_s(cell.host) - start_s > 0.1
    clamps = {clamp for command in sent for clamp in command.clamps}
    assert clamps & {"safety: TCP acceleration", "safety: joint acceleration"}
    assert np.linalg.norm(arm.observe().tcp_pose[:3, 3] - pose[:3, 3]) < 1e-3
    cell.robot.gripper.move(100, 255, 255)
    assert cell.gripper_emulator.registers["FOR"] == 0  # the FOR ceiling
    outside = pose.copy()
    outside[2, 3] = -0.05  # below the table
    with pytest.raises(SafetyStop, match="outside the workspace"):
        move_linear(cell.robot, outside, 0.1, 0.5)


def _controller_time_s(host: str) -> float:
    """The emulated controller's clock: its control periods so far, whatever the load on this machine."""
    return json.loads(dashboard(host, "emulate state"))["time_s"]
