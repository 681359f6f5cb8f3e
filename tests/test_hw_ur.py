"""The real ur_rtde client (RTDEControlInterface, RTDEReceiveInterface) against the project's UR emulator, and the
URArm driver on top of it. Independent truth: the DH forward kinematics and the commanded targets."""

from __future__ import annotations

import gc
import json
import time

import numpy as np
import pytest
from hw_fixtures import dashboard, hold_the_interpreter, ur_emulator, wait_until

from v2f.control.motion import move_joints, move_linear
from v2f.hw.backend import ControllerClock, WallClock
from v2f.hw.emulators.ur_motion import tcp_pose
from v2f.hw.ur_arm import ArmFault, URArm
from v2f.robot.interfaces import Robot

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")
pytestmark = pytest.mark.slow  # the UR emulator in a subprocess
TCP = [0.0, 0.0, 0.156, 0.0, 0.0, 0.0]


@pytest.fixture
def ur():
    with ur_emulator() as (process, host):
        receive = rtde_receive.RTDEReceiveInterface(host, 125.0)
        control = rtde_control.RTDEControlInterface(host, 125.0)
        yield process, host, control, receive
        control.disconnect()
        receive.disconnect()


def test_the_real_client_moves_with_movej_and_movel(ur):
    _, _, control, receive = ur
    assert control.isProgramRunning()
    assert control.setTcp(TCP)
    time.sleep(0.05)
    q0 = np.array(receive.getActualQ())
    target_q = q0 + np.array([0.1, -0.05, 0.05, 0.05, -0.05, 0.1])
    assert control.moveJ(target_q.tolist(), 1.0, 2.0)
    # The receive link may trail the move's end by a few packets on a loaded machine; the arm then stays there.
    assert wait_until(lambda: np.allclose(receive.getActualQ(), target_q, atol=1e-6))
    start = np.array(receive.getActualTCPPose())
    goal = start + np.array([0.03, -0.02, 0.04, 0.0, 0.0, 0.0])
    t0_s = receive.getTimestamp()
    assert control.moveL(goal.tolist(), 0.1, 0.5)
    elapsed_s = receive.getTimestamp() - t0_s  # on the controller's clock
    reached = np.array(receive.getActualTCPPose())
    assert np.linalg.norm(reached[:3] - goal[:3]) < 1e-4
    # The reported pose is the DH flange plus the TCP offset at the reported joints.
    assert np.allclose(tcp_pose(np.array(receive.getActualQ()), np.array(TCP))[:3], reached[:3], atol=1e-9)
    # 54 mm at 0.1 m/s with 0.5 m/s^2 ramps takes 0.74 s; the client blocks for the move.
    assert elapsed_s > 0.6


def test_the_real_client_stops_an_asynchronous_move(ur):
    _, _, control, receive = ur
    assert control.setTcp(TCP)
    time.sleep(0.05)  # the receive interface's next package carries the new TCP
    start = np.array(receive.getActualTCPPose())
    goal = start + np.array([0.0, 0.0, 0.15, 0.0, 0.0, 0.0])
    assert control.moveL(goal.tolist(), 0.1, 0.5, True)
    assert wait_until(lambda: receive.getActualTCPPose()[2] > start[2] + 0.02)
    control.stopL(2.0)
    assert not control.getAsyncOperationProgressEx().isAsyncOperationRunning()
    stopped = _height_at_rest(receive)  # the receive stream's packets trail the stop on a loaded machine
    assert stopped is not None and stopped < goal[2] - 0.05  # at rest, short of the goal


def _height_at_rest(receive, span_s: float = 0.2, timeout_s: float = 3.0) -> float | None:
    """The TCP's height once it has stayed within 10 um over `span_s` of the controller's clock (None: still moving
    after `timeout_s` of wall time)."""
    deadline = time.monotonic() + timeout_s
    t0, z0 = receive.getTimestamp(), receive.getActualTCPPose()[2]
    while time.monotonic() < deadline:
        time.sleep(0.01)
        t, z = receive.getTimestamp(), receive.getActualTCPPose()[2]
        if abs(z - z0) > 1e-5:
            t0, z0 = t, z
        elif t - t0 >= span_s:
            return z0
    return None


def test_the_real_client_follows_a_servoj_stream_and_holds_its_last_target(ur):
    _, _, control, receive = ur
    q0 = np.array(receive.getActualQ())
    ramp = np.linspace(0.0, 0.05, 40)[:, None] * np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0])
    for q in q0 + ramp:  # 40 targets at 125 Hz: 0.05 rad in 0.32 s
        start = control.initPeriod()
        assert control.servoJ(q.tolist(), 0.0, 0.0, 0.008, 0.1, 300.0)
        control.waitPeriod(start)
    time.sleep(0.1)  # the stream stopped: the arm holds the last target
    assert np.allclose(receive.getActualQ(), q0 + ramp[-1], atol=1e-6)
    assert control.servoStop()
    time.sleep(0.05)
    assert np.allclose(receive.getActualQ(), q0 + ramp[-1], atol=1e-6) and control.isProgramRunning()


def test_the_watchdog_stops_the_program_when_the_pc_goes_quiet(ur):
    _, host, control, _ = ur
    assert control.setWatchdog(20.0)  # 50 ms
    for _ in range(10):
        assert control.kickWatchdog()
        time.sleep(0.02)
    assert control.isProgramRunning()
    assert wait_until(lambda: not control.isProgramRunning(), timeout_s=1.0)  # how soon: benchmarks/run.py
    assert any("RTDE watchdog expired" in event for event in json.loads(dashboard(host, "emulate events")))


def test_a_protective_stop_makes_commands_fail_and_is_reported(ur):
    _, host, control, receive = ur
    assert dashboard(host, "emulate protective_stop") == "ok"
    assert wait_until(receive.isProtectiveStopped)
    pose = receive.getActualTCPPose()
    pose[2] += 0.02
    assert control.moveL(pose, 0.1, 0.5) is False
    assert dashboard(host, "safetystatus") == "Safetystatus: PROTECTIVE_STOP"
    assert dashboard(host, "unlock protective stop") == "Protective stop releasing"
    assert wait_until(lambda: not receive.isProtectiveStopped())


def test_urarm_reports_its_tcp_in_the_controllers_kinematics():
    with ur_emulator() as (_, host):
        arm = URArm(host, frequency_hz=125.0)
        arm.connect()
        try:
            state = arm.observe()
            assert np.allclose(state.tcp_pose[:3, 3], tcp_pose(state.q, np.array(TCP))[:3], atol=1e-9)
            pose = state.tcp_pose.copy()
            pose[:3, 3] += [0.02, -0.01, 0.03]
            robot = Robot(arm, None, None, None, WallClock())  # the motions need the arm and a clock alone
            assert move_linear(robot, pose, 0.1, 0.5)
            assert np.linalg.norm(arm.observe().tcp_pose[:3, 3] - pose[:3, 3]) < 1e-3
            time.sleep(0.3)  # the keepalive kicks the watchdog while nothing streams; the next stream still runs
            assert move_joints(robot, state.q, 1.0, 2.0)
            assert np.allclose(arm.observe().q, state.q, atol=1e-3)
        finally:
            arm.disconnect()


def test_the_cells_clock_is_the_controllers_and_carries_on_without_it():
    """A settle on the cell spans that much of the controller's time, also when the controller runs slower than real
    time (a loaded PC behind an emulator); a frozen or lost controller never holds a wait (a safe stop's opening)."""
    with ur_emulator() as (_, host):
        # An emulator stall shorter than stale_s never lets wall time into the clock.
        arm = URArm(host, frequency_hz=125.0, stale_s=0.3)
        clock = ControllerClock(arm)
        arm.connect()
        try:
            assert dashboard(host, "emulate speed 0.4") == "ok"
            for _ in range(3):
                before, wall = arm.receive.getTimestamp(), time.monotonic()
                clock.sleep(0.1)
                # The clock leads the last packet by at most one receive period.
                assert arm.receive.getTimestamp() - before >= 0.1 - 1.0 / arm.frequency_hz - 1e-9
                # 0.25 s at 0.4x, less that period's lead: a wall clock would have stopped at 0.1 s.
                assert time.monotonic() - wall > (0.1 - 2.0 / arm.frequency_hz) / 0.4
            assert dashboard(host, "emulate speed 1") == "ok"
            dashboard(host, "emulate freeze")
            frozen, start = clock.now(), time.monotonic()
            clock.sleep(0.3)
            assert clock.now() - frozen >= 0.3 and time.monotonic() - start < 5.0
            dashboard(host, "emulate thaw")
            assert clock.now() >= frozen + 0.3  # never backwards when the timestamp moves on
        finally:
            arm.disconnect()
        carried = clock.now()
        clock.sleep(0.05)
        assert clock.now() >= carried + 0.05


def test_a_stall_past_the_watchdog_stops_the_program_and_the_arm_says_why():
    with ur_emulator() as (_, host):
        arm = URArm(host, frequency_hz=125.0, watchdog_hz=10.0)
        arm.connect()
        try:
            time.sleep(0.3)  # idle, kicked by the keepalive
            assert arm.control.isProgramRunning()
            hold_the_interpreter(0.4)
            assert wait_until(lambda: not arm.control.isProgramRunning())
            q = arm.observe().q
            with pytest.raises(ArmFault, match=r"RTDE watchdog went (\d+) ms without a kick, past its 100 ms") as fault:
                arm.servo(q, 0.008)
            assert int(fault.value.args[0].split("went ")[1].split(" ms")[0]) >= 400
        finally:
            arm.disconnect()


def test_a_long_sessions_heap_does_not_stall_the_watchdog():
    heap = [[] for _ in range(4_000_000)]  # what a long session holds, in objects the collector traverses
    start = time.perf_counter()
    gc.collect()
    if time.perf_counter() - start < 0.15:
        pytest.skip("this machine collects 4 M objects faster than the 100 ms watchdog")
    with ur_emulator() as (_, host):
        arm = URArm(host, frequency_hz=125.0, watchdog_hz=10.0)
        arm.connect()
        try:
            for _ in range(3):
                start = time.perf_counter()
                gc.collect()
                assert time.perf_counter() - start < 0.05  # the heap from before connect() is not traversed
                time.sleep(0.15)
            assert arm.control.isProgramRunning()
        finally:
            arm.disconnect()
    start = time.perf_counter()
    gc.collect()
    assert time.perf_counter() - start > 0.1 and len(heap)  # traversed again once disconnected


def test_urarm_detects_stale_data_and_a_dead_controller():
    with ur_emulator() as (process, host):
        arm = URArm(host, frequency_hz=125.0, stale_s=0.1)
        arm.connect()
        dashboard(host, "emulate freeze")
        time.sleep(0.2)
        with pytest.raises(ArmFault, match="stale data"):
            arm.observe()
        dashboard(host, "emulate thaw")
        assert wait_until(lambda: _fresh(arm))
        process.kill()
        process.wait()
        time.sleep(0.2)
        with pytest.raises(ArmFault):
            arm.observe()
        arm.disconnect()


def _fresh(arm: URArm) -> bool:
    try:
        arm.observe()
        return True
    except ArmFault:
        return False
