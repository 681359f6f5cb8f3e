"""The safety layer between the controller and the hardware drivers. It fails closed.

- Software clamps on every servo target: joint and TCP speed and acceleration, each named in what the arm returns;
  a workspace box for targets; the gripper's speed and force registers. The controller's safety configuration on
  the UR cannot be overridden from the PC, so these sit below it, not instead of it.
- Over-force from the load cell (checked at every read and every arm cycle): open the gripper, stop the arm.
- Stale or missing data, a fault or a lost connection from any device: stop the arm, open the gripper.
- After a trip the layer is latched: only stopping and opening are passed on until a new `connect()`.
- Every trip leaves a record (time, device, reason, what was done) in `SafetyMonitor.records`.

A trip raises `SafetyStop`, an `Abort`, so the controller ends the episode the way it ends any abort.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import asdict, dataclass

import numpy as np

from v2f.robot.faults import Abort, DeviceFault
from v2f.robot.gripper_2f85 import POS_OPEN, force_of_for
from v2f.robot.interfaces import ArmState, ForceReading, GripperState, Robot, StereoImage
from v2f.robot.ur10e import (
    CELL_MAX_JOINT_ACCEL_RAD_S2,
    CELL_MAX_JOINT_SPEED_RAD_S,
    CELL_MAX_TCP_ACCEL_M_S2,
    CELL_MAX_TCP_SPEED_M_S,
    UR10E_MAX_JOINT_ACCEL_RAD_S2,
    UR10E_MAX_JOINT_SPEED_RAD_S,
    UR10E_MAX_TCP_ACCEL_M_S2,
    UR10E_MAX_TCP_SPEED_M_S,
    UR10E_REACH_M,
    tool_pose,
)

OPEN = int(POS_OPEN)  # the POS request that opens fully
SLACK_RAD = 1e-9  # rounding: a profile planned exactly at a limit is not clamped


@dataclass(frozen=True)
class SafetyLimits:
    max_tcp_speed_m_s: float = CELL_MAX_TCP_SPEED_M_S
    max_tcp_accel_m_s2: float = CELL_MAX_TCP_ACCEL_M_S2
    max_joint_speed_rad_s: float = CELL_MAX_JOINT_SPEED_RAD_S
    max_joint_accel_rad_s2: float = CELL_MAX_JOINT_ACCEL_RAD_S2
    max_force_n: float = 5.0  # the load cell's absolute limit, whatever the model predicts
    max_gripper_speed: int = 255  # SPE register ceiling
    max_gripper_force: int = 0  # FOR register ceiling: 0 is the 2F-85's lowest motor current, about 20 N
    workspace_min_m: tuple[float, float, float] = (0.2, -0.8, 0.03)  # TCP targets, in the robot base frame
    workspace_max_m: tuple[float, float, float] = (1.1, 0.8, 0.9)

    def __post_init__(self) -> None:
        """Every limit finite, positive and no looser than the devices allow (hw/README.md): a limit past what the
        arm or the gripper can do would never trip, which is the same as switching its check off."""
        from v2f.config import ranged
        from v2f.errors import InputError

        ranged("[safety] max_tcp_speed_m_s", self.max_tcp_speed_m_s, float, 0.0, UR10E_MAX_TCP_SPEED_M_S, True)
        ranged("[safety] max_tcp_accel_m_s2", self.max_tcp_accel_m_s2, float, 0.0, UR10E_MAX_TCP_ACCEL_M_S2, True)
        speed = UR10E_MAX_JOINT_SPEED_RAD_S
        ranged("[safety] max_joint_speed_rad_s", self.max_joint_speed_rad_s, float, 0.0, speed, True)
        accel = UR10E_MAX_JOINT_ACCEL_RAD_S2
        ranged("[safety] max_joint_accel_rad_s2", self.max_joint_accel_rad_s2, float, 0.0, accel, True)
        ranged("[safety] max_gripper_speed", self.max_gripper_speed, int, 0, 255)
        ranged("[safety] max_gripper_force", self.max_gripper_force, int, 0, 255)
        # The over-force stop must be able to trip: below what the gripper pushes at its FOR ceiling.
        ceiling = force_of_for(self.max_gripper_force)
        ranged("[safety] max_force_n", self.max_force_n, float, 0.0, ceiling, True)
        for name in ("workspace_min_m", "workspace_max_m"):
            for value in getattr(self, name):
                ranged(f"[safety] {name}", value, float, -UR10E_REACH_M, UR10E_REACH_M)
        if any(lo >= hi for lo, hi in zip(self.workspace_min_m, self.workspace_max_m, strict=True)):
            raise InputError("[safety] workspace_min_m must be below workspace_max_m on every axis")


class SafetyStop(Abort):
    """The safety layer stopped the cell; the message says which device and why."""


@dataclass
class SafetyRecord:
    time_s: float
    device: str
    reason: str
    actions: list[str]


class SafetyMonitor:
    def __init__(self, robot: Robot, limits: SafetyLimits) -> None:
        self.inner, self.limits = robot, limits
        self.records: list[SafetyRecord] = []
        self.latched = False

    def trip(self, device: str, reason: str) -> SafetyStop:
        """Stop the arm and open the gripper (each best effort), record it, and return the exception to raise."""
        reason = reason.removeprefix(f"{device}: ")  # the drivers name their device already
        if self.latched:  # already stopped: just record what else went wrong
            self.records.append(SafetyRecord(time.time(), device, reason, ["already stopped"]))
            return SafetyStop(f"{device}: {reason}")
        actions = []
        try:
            sent = self.inner.arm.stop()
            actions.append(
                "arm stop sent"
                if sent is not False
                else "arm stop not sent: no live link (the controller's watchdog stops the arm)"
            )
        except DeviceFault as exc:
            actions.append(f"arm stop failed: {exc}")
        try:
            self.inner.gripper.move(OPEN, self.limits.max_gripper_speed, self.limits.max_gripper_force)
            actions.append("gripper open sent")
        except DeviceFault as exc:
            actions.append(f"gripper open failed: {exc}")
        self.latched = True
        self.records.append(SafetyRecord(time.time(), device, reason, actions))
        return SafetyStop(f"{device}: {reason}")

    def check_force(self, reading: ForceReading) -> None:
        if reading.force_n > self.limits.max_force_n:
            raise self.trip("load cell", f"over-force {reading.force_n:.3f} N > {self.limits.max_force_n:.3f} N")

    def cycle(self) -> None:
        """Run during every arm cycle: the load cell must be fresh and below the limit."""
        try:
            reading = self.inner.load_cell.observe()
        except DeviceFault as exc:
            raise self.trip("load cell", str(exc)) from None
        self.check_force(reading)

    def refuse_if_latched(self, what: str) -> None:
        if self.latched:
            raise SafetyStop(f"{what} refused: the safety layer tripped ({self.records[-1].reason})")

    def to_json(self) -> list[dict]:
        return [asdict(r) for r in self.records]


class _Guarded:
    """One device behind the monitor: its faults become trips (or, while connecting, a plain stop)."""

    device = ""  # its name in records and messages

    def __init__(self, monitor: SafetyMonitor, inner) -> None:
        self.monitor, self.inner = monitor, inner

    def _setup(self, call):
        """Connecting or activating: nothing moves yet, so a fault stops the episode without a trip."""
        try:
            return call()
        except DeviceFault as exc:
            raise SafetyStop(f"{self.device}: {str(exc).removeprefix(self.device + ': ')}") from None

    def _guard(self, call):
        try:
            return call()
        except DeviceFault as exc:
            raise self.monitor.trip(self.device, str(exc)) from None

    def connect(self) -> None:
        self._setup(self.inner.connect)

    def disconnect(self) -> None:
        self.inner.disconnect()


class SafeArm(_Guarded):
    device = "arm"

    def __init__(self, monitor: SafetyMonitor) -> None:
        super().__init__(monitor, monitor.inner.arm)
        self.inner.monitor = monitor.cycle
        self._sent: np.ndarray | None = None  # the last target sent, and the step that reached it
        self._step: np.ndarray | None = None
        self._tcp_speed = 0.0  # m/s over the last tick

    def connect(self) -> None:
        super().connect()
        self.monitor.latched = False
        self._sent, self._step, self._tcp_speed = None, None, 0.0

    def observe(self) -> ArmState:
        state = self._guard(self.inner.observe)
        if state.protective_stop:
            raise self.monitor.trip("arm", "protective stop")
        return state

    @property
    def period_s(self) -> float:
        return self.inner.period_s

    def _tool_position(self, q: np.ndarray) -> np.ndarray:
        return tool_pose(q, self.inner.tcp_offset_m)[:3, 3]

    def servo(self, q_target_rad: np.ndarray, dt_s: float) -> tuple[np.ndarray, tuple[str, ...]]:
        """The target within the joint speed and acceleration and the TCP speed and acceleration limits (each clamp
        named in the result), refused outside the workspace, then sent."""
        self.monitor.refuse_if_latched("servo")
        lim = self.monitor.limits
        previous = self._sent if self._sent is not None else self.observe().q
        step, clamps = np.asarray(q_target_rad, float) - previous, []

        def clamp(ratio: float, name: str) -> None:
            nonlocal step
            if ratio > 1:
                step = step / ratio
                clamps.append(f"safety: {name}")

        clamp(np.abs(step).max() / (lim.max_joint_speed_rad_s * dt_s + SLACK_RAD), "joint speed")
        # Speeding up is limited, slowing down never is: stopping is always allowed.
        last = self._step if self._step is not None else np.zeros(6)
        allowed = np.where(np.sign(step) == np.sign(last), np.abs(last), 0.0) + lim.max_joint_accel_rad_s2 * dt_s**2
        clamp(float((np.abs(step) / (allowed + SLACK_RAD)).max()), "joint acceleration")
        here = self._tool_position(previous)
        # Over one tick the TCP's travel is linear in the joint step: scaling the step scales the travel.
        tcp_speed = np.linalg.norm(self._tool_position(previous + step) - here) / dt_s
        for limit_m_s, name in (
            (lim.max_tcp_speed_m_s, "TCP speed"),
            (self._tcp_speed + lim.max_tcp_accel_m_s2 * dt_s, "TCP acceleration"),
        ):
            ratio = tcp_speed / (limit_m_s + 1e-9)
            clamp(ratio, name)
            tcp_speed /= max(ratio, 1.0)
        target = previous + step
        position = self._tool_position(target)
        lo, hi = np.asarray(lim.workspace_min_m), np.asarray(lim.workspace_max_m)
        if not (np.all(position >= lo) and np.all(position <= hi)):
            raise self.monitor.trip("arm", f"servo target {np.round(position, 3).tolist()} outside the workspace")
        sent, inner_clamps = self._guard(lambda: self.inner.servo(target, dt_s))
        self._sent, self._step = sent, sent - previous
        self._tcp_speed = float(np.linalg.norm(position - here)) / dt_s
        return sent, (*clamps, *inner_clamps)

    def stop(self) -> None:
        self._sent, self._step, self._tcp_speed = None, None, 0.0
        # A dead link cannot be commanded; the controller's RTDE watchdog stops the arm then.
        with contextlib.suppress(DeviceFault):
            self.inner.stop()


class SafeGripper(_Guarded):
    device = "gripper"

    def __init__(self, monitor: SafetyMonitor) -> None:
        super().__init__(monitor, monitor.inner.gripper)

    def activate(self) -> None:
        self._setup(self.inner.activate)

    def observe(self) -> GripperState:
        state = self._guard(self.inner.observe)
        if state.fault:
            from v2f.hw.robotiq_socket import fault_name

            raise self.monitor.trip("gripper", f"fault {fault_name(state.fault)}")
        return state

    def move(self, position: int, speed: int, force: int) -> None:
        lim = self.monitor.limits
        opening = position <= OPEN
        if not opening:
            self.monitor.refuse_if_latched("gripper close")
        try:
            self.inner.move(position, min(speed, lim.max_gripper_speed), min(force, lim.max_gripper_force))
        except DeviceFault as exc:
            if opening and self.monitor.latched:
                return  # already tripped: the record says the gripper could not be opened
            raise self.monitor.trip("gripper", str(exc)) from None


class SafeLoadCell(_Guarded):
    device = "load cell"

    def __init__(self, monitor: SafetyMonitor) -> None:
        super().__init__(monitor, monitor.inner.load_cell)
        self._resets = 0

    def tare(self) -> None:
        self._guard(self.inner.tare)
        self._resets = getattr(self.inner, "resets", 0)

    def observe(self) -> ForceReading:
        try:
            reading, fault = self.inner.observe(), None
        except DeviceFault as exc:
            reading, fault = None, str(exc)
        # Checked after the read, failed or not: a reset also clears the reading, and it is the cause to report.
        if getattr(self.inner, "resets", 0) != self._resets:
            raise self.monitor.trip("load cell", "the amplifier reset since the tare: its zero is lost")
        if fault is not None:
            raise self.monitor.trip(self.device, fault)
        self.monitor.check_force(reading)
        return reading


class SafeCamera(_Guarded):
    device = "camera"

    def __init__(self, monitor: SafetyMonitor) -> None:
        super().__init__(monitor, monitor.inner.camera)

    def observe(self, left_only: bool = False) -> StereoImage:
        return self._guard(lambda: self.inner.observe(left_only))


def safe_robot(robot: Robot, limits: SafetyLimits) -> tuple[Robot, SafetyMonitor]:
    monitor = SafetyMonitor(robot, limits)
    return Robot(
        SafeArm(monitor), SafeGripper(monitor), SafeLoadCell(monitor), SafeCamera(monitor), robot.clock
    ), monitor
