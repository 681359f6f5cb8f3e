"""No configuration value can switch a safety check off: each safety-relevant setting at the loosest value that
`hw/example.toml` accepts (found by bisection against the config's own validation, so a loosened bound is tested
too) still trips its check, with the real drivers against the emulated devices: the over-force stop, the load
cell's and the arm's stale-data stops, and the controller's RTDE watchdog. (The load cell's scale at either end of
its range fails the weighing at connect: tests/test_hw_backend.py.)"""

from __future__ import annotations

import time

import pytest
from hw_fixtures import EXAMPLE, dashboard, hold_the_interpreter, loosest, ur_emulator, wait_until

from v2f.hw.backend import WallClock
from v2f.hw.config import load_hw_config
from v2f.hw.emulators.loadcell import LoadCellEmulator
from v2f.hw.emulators.robotiq_socket import EmulatedGripper, RobotiqSocketEmulator
from v2f.hw.loadcell import LoadCellFault, SerialLoadCell
from v2f.hw.robotiq_socket import SocketGripper
from v2f.hw.safety import SafetyStop, safe_robot
from v2f.hw.ur_arm import ArmFault, URArm
from v2f.robot.faults import DeviceFault
from v2f.robot.interfaces import Robot

pytest.importorskip("rtde_control")
pytestmark = pytest.mark.slow  # the UR and load-cell emulators


@pytest.fixture
def load_cell():
    with LoadCellEmulator(rate_hz=200.0) as emulator:
        yield emulator


def test_the_over_force_stop_trips_at_the_loosest_limit(load_cell):
    gripper_force = loosest("safety.max_gripper_force", 10**6)
    limit_n = loosest("safety.max_force_n", 1e9, (f"safety.max_gripper_force={gripper_force}",))
    config = load_hw_config(EXAMPLE, [f"safety.max_gripper_force={gripper_force}", f"safety.max_force_n={limit_n}"])
    assert config.safety.max_force_n == pytest.approx(235.0, rel=1e-6)  # the 2F-85 at FOR 255 (its manual)
    with ur_emulator() as (_, host), RobotiqSocketEmulator(EmulatedGripper()) as grip:
        inner = Robot(
            URArm(host, frequency_hz=125.0),
            SocketGripper("127.0.0.1", grip.port),
            SerialLoadCell(load_cell.url),
            camera=None,
            clock=WallClock(),
        )
        robot, monitor = safe_robot(inner, config.safety)
        for device in (robot.arm, robot.gripper, robot.load_cell):
            device.connect()
        try:
            robot.gripper.activate()
            assert wait_until(lambda: _reads(robot.load_cell))
            robot.load_cell.tare()
            load_cell.force_n = limit_n + 0.5  # the gripper pushing past the limit
            time.sleep(0.1)
            with pytest.raises(SafetyStop, match=r"load cell: over-force 235\.500 N > 235\.000 N"):
                robot.send_action(robot.hold())
            assert monitor.records[0].actions == ["arm stop sent", "gripper open sent"]
        finally:
            for device in (robot.load_cell, robot.gripper, robot.arm):
                device.disconnect()


def test_the_load_cells_stale_data_stop_trips_at_the_loosest_limit(load_cell):
    stale_s = loosest("loadcell.stale_s", 1e9)
    assert stale_s == pytest.approx(0.5, rel=1e-6)
    cell = SerialLoadCell(load_cell.url, stale_s=stale_s)
    cell.connect()
    try:
        assert wait_until(lambda: _reads(cell))
        load_cell.silent = True
        time.sleep(stale_s + 0.1)
        with pytest.raises(LoadCellFault, match="stale data"):
            cell.observe()
    finally:
        cell.disconnect()


def _reads(device) -> bool:
    try:
        device.observe()
    except DeviceFault:
        return False
    return True


def _stale(arm) -> bool:
    try:
        arm.observe()
    except ArmFault as fault:
        assert "stale data" in str(fault)
        return True
    return False


def test_the_arms_stale_data_stop_and_the_watchdog_trip_at_their_loosest_limits():
    watchdog_hz = loosest("robot.watchdog_hz", 0.0)
    stale_s = loosest("robot.stale_s", 1e9, (f"robot.watchdog_hz={watchdog_hz}",))
    assert watchdog_hz == pytest.approx(1.0, rel=1e-6) and stale_s == pytest.approx(1.0, rel=1e-6)
    with ur_emulator() as (_, host):
        arm = URArm(host, frequency_hz=125.0, stale_s=stale_s, watchdog_hz=watchdog_hz)
        arm.connect()
        try:
            q = arm.observe().q
            dashboard(host, "emulate freeze")
            # Stale from the last advance the driver saw: within stale_s of the freeze and one keepalive poll.
            assert wait_until(lambda: _stale(arm), timeout_s=stale_s + 1.0)
            dashboard(host, "emulate thaw")
            assert wait_until(lambda: _reads(arm))
            # A PC silent for longer than the watchdog's period: the controller stops the program by itself.
            hold_the_interpreter(1.0 / watchdog_hz + 0.3)
            assert wait_until(lambda: not arm.control.isProgramRunning())
            with pytest.raises(ArmFault, match=r"RTDE watchdog went \d+ ms without a kick, past its 1000 ms"):
                arm.servo(q, arm.period_s)
        finally:
            arm.disconnect()
