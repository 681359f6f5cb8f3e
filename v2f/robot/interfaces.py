"""Typed observations and the device protocols every backend implements (SI units, world frame = robot base frame
of the workcell: poses are 4x4 homogeneous matrices)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from v2f.robot.camera import Intrinsics
from v2f.robot.command import GripperRequest, JointLimits, SentCommand, StepCommand, limit_step


@dataclass(frozen=True)
class ArmState:
    q: np.ndarray  # joint angles (rad), the controller's zeros and directions
    qd: np.ndarray  # joint speeds (rad/s)
    tcp_pose: np.ndarray  # 4x4, in the workcell frame
    timestamp_s: float  # when it was read, on the robot's clock (sim time in the twin, monotonic on hardware)
    protective_stop: bool = False


@dataclass(frozen=True)
class GripperState:
    position: int  # the POS register, 0 open .. 255 closed
    width_m: float
    object_status: int  # OBJ: 0 moving, 1 contact opening, 2 contact closing, 3 at target
    fault: int
    timestamp_s: float


@dataclass(frozen=True)
class ForceReading:
    force_n: float  # squeeze between the pads, positive
    timestamp_s: float


@dataclass(frozen=True)
class StereoImage:
    left: np.ndarray  # (h, w, 3) uint8 RGB
    right: np.ndarray | None  # None when only the left image was asked for
    depth: np.ndarray | None  # (h, w) metres along the optical axis of the left camera, when the camera gives it
    intrinsics: Intrinsics
    timestamp_s: float


class Clock(Protocol):
    def now(self) -> float: ...
    def sleep(self, seconds: float) -> None: ...


class Arm(Protocol):
    period_s: float  # the tick at which it takes servo targets

    def connect(self) -> None: ...
    def disconnect(self) -> None: ...
    def observe(self) -> ArmState: ...
    def servo(self, q_target_rad: np.ndarray, dt_s: float) -> tuple[np.ndarray, tuple[str, ...]]:
        """Send one servo target and return once `dt_s` has passed: (the target sent, the clamps applied)."""
        ...

    def stop(self) -> None: ...


class Gripper(Protocol):
    def connect(self) -> None: ...
    def disconnect(self) -> None: ...
    def activate(self) -> None: ...
    def observe(self) -> GripperState: ...
    def move(self, position: int, speed: int, force: int) -> None: ...


class LoadCell(Protocol):
    def connect(self) -> None: ...
    def disconnect(self) -> None: ...
    def tare(self) -> None: ...
    def observe(self) -> ForceReading: ...


class StereoCamera(Protocol):
    def connect(self) -> None: ...
    def disconnect(self) -> None: ...
    def observe(self, left_only: bool = False) -> StereoImage:
        """The current pair with depth; with `left_only`, the left image alone (a recorder's frame: the right image
        and the depth are the expensive part, a render or a stereo match)."""
        ...


@dataclass
class Robot:
    """The devices of one workcell, as the controller sees them. Every tick of motion goes through `send_action`,
    on every backend: it is where limits apply and where a recorder listens."""

    arm: Arm
    gripper: Gripper
    load_cell: LoadCell
    camera: StereoCamera
    clock: Clock
    limits: JointLimits = field(default_factory=JointLimits)
    listeners: list[Callable[[SentCommand], None]] = field(default_factory=list, repr=False)
    last_target: np.ndarray | None = field(default=None, repr=False)  # the last servo target sent
    last_request: GripperRequest | None = field(default=None, repr=False)  # the last gripper request sent
    stopped: bool = field(default=False, repr=False)

    def connect(self) -> None:
        # The arm comes last: once its program runs, a PC that stalls (a camera SDK opening, a library loading)
        # for longer than the RTDE watchdog's period stops it.
        for device in (self.gripper, self.load_cell, self.camera, self.arm):
            device.connect()
        self.gripper.activate()
        self.last_target, self.last_request, self.stopped = None, None, False

    def send_action(self, command: StepCommand) -> SentCommand:
        """Run one tick of `command`: the gripper request when it changed (a repeated request would reset the
        device's object detection), then the limited servo target for `command.dt_s`. Once the arm is stopped only
        the gripper part is sent, and the tick passes on the clock. Returns what was sent."""
        request = command.gripper if command.gripper != self.last_request else None
        if request is not None:
            self.gripper.move(request.position, request.speed, request.force)
            self.last_request = request
        time_s = self.clock.now()
        if self.stopped:
            self.clock.sleep(command.dt_s)
            sent = SentCommand(self.last_target, request, ("stopped",), time_s)
        else:
            measured = self.arm.observe().q
            previous = measured if self.last_target is None else self.last_target
            q, clamps = limit_step(command, previous, measured, self.limits)
            self.last_target, arm_clamps = self.arm.servo(q, command.dt_s)
            sent = SentCommand(self.last_target, request, clamps + arm_clamps, time_s)
        for listener in self.listeners:
            listener(sent)
        return sent

    def hold(self, gripper: GripperRequest | None = None) -> StepCommand:
        """One arm period at the last target (the arm's position before any), with an optional gripper request."""
        q = self.arm.observe().q if self.last_target is None else self.last_target
        return StepCommand(q, gripper=gripper, dt_s=self.arm.period_s)

    def wait(self, seconds: float) -> None:
        """Let `seconds` pass holding the arm's target: ticks through `send_action`, so that the arm stays watched
        and a recorder keeps recording."""
        end = self.clock.now() + seconds
        while self.clock.now() < end - 1e-9:
            self.send_action(self.hold())

    def stop(self) -> None:
        """Stop the arm where it is; until the next `connect()` only gripper requests are sent."""
        self.stopped = True
        self.arm.stop()

    def disconnect(self) -> None:
        for device in (self.camera, self.load_cell, self.gripper, self.arm):
            device.disconnect()
