"""Typed observations and the device protocols every backend implements (SI units, world frame = robot base frame
of the workcell: poses are 4x4 homogeneous matrices)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from v2f.robot.camera import Intrinsics


@dataclass(frozen=True)
class ArmState:
    q: np.ndarray  # joint angles (rad), the controller's zeros and directions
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
    right: np.ndarray
    depth: np.ndarray | None  # (h, w) metres along the optical axis of the left camera, when the camera gives it
    intrinsics: Intrinsics
    timestamp_s: float


class Clock(Protocol):
    def now(self) -> float: ...
    def sleep(self, seconds: float) -> None: ...


class Arm(Protocol):
    def connect(self) -> None: ...
    def disconnect(self) -> None: ...
    def observe(self) -> ArmState: ...
    def move_joints(self, q: np.ndarray, speed_rad_s: float, accel_rad_s2: float) -> bool: ...
    def move_linear(self, pose: np.ndarray, speed_m_s: float, accel_m_s2: float) -> bool: ...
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
    def observe(self) -> StereoImage: ...


@dataclass
class Robot:
    """The devices of one workcell, as the controller sees them."""

    arm: Arm
    gripper: Gripper
    load_cell: LoadCell
    camera: StereoCamera
    clock: Clock

    def connect(self) -> None:
        for device in (self.arm, self.gripper, self.load_cell, self.camera):
            device.connect()
        self.gripper.activate()

    def disconnect(self) -> None:
        for device in (self.camera, self.load_cell, self.gripper, self.arm):
            device.disconnect()
