"""One control tick's command: the unit every policy emits and every backend executes.

A `StepCommand` carries a joint target (a position, or a velocity integrated over the tick like speedJ) and, when
something changes, a gripper request (the 2F-85's POS, SPE and FOR registers). `limit_step` turns it into the servo
target a backend may send: within each joint's speed limit, its range, and a lead over the measured joints that
keeps a blocked arm from winding up a large correction. Whatever it changed is named in the `SentCommand`, and the
safety layer adds its own clamps there: nothing is limited silently.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from v2f.robot.ur10e import CONTROL_PERIOD_S, JOINT_LIMIT_RAD

# UR's published joint speed limits for the UR10e: 120 deg/s at the base and shoulder, 180 deg/s elsewhere.
UR10E_JOINT_SPEED_RAD_S = np.radians([120.0, 120.0, 180.0, 180.0, 180.0, 180.0])


@dataclass(frozen=True)
class GripperRequest:
    """A 2F-85 request: POS (0 open .. 255 closed), SPE and FOR registers."""

    position: int
    speed: int = 255
    force: int = 0

    def __post_init__(self) -> None:
        for name in ("position", "speed", "force"):
            value = getattr(self, name)
            if not (isinstance(value, int | np.integer) and 0 <= value <= 255):
                raise ValueError(f"gripper request: {name} must be a register value 0..255, got {value!r}")


@dataclass(frozen=True)
class StepCommand:
    """What a policy asks for during one tick of `dt_s` seconds."""

    joints: np.ndarray  # (6,) rad for mode "position", rad/s for mode "velocity"
    mode: Literal["position", "velocity"] = "position"
    gripper: GripperRequest | None = None  # None: leave the gripper's last request as it is
    dt_s: float = CONTROL_PERIOD_S

    def __post_init__(self) -> None:
        joints = np.asarray(self.joints, float)
        if joints.shape != (6,) or not np.all(np.isfinite(joints)):
            raise ValueError(f"step command: joints must be 6 finite numbers, got {self.joints!r}")
        if self.mode not in ("position", "velocity"):
            raise ValueError(f"step command: mode must be 'position' or 'velocity', got {self.mode!r}")
        if not self.dt_s > 0:
            raise ValueError(f"step command: dt_s must be positive, got {self.dt_s!r}")
        object.__setattr__(self, "joints", joints)


@dataclass(frozen=True)
class SentCommand:
    """What a backend actually sent for one tick."""

    q_target_rad: np.ndarray  # the servo target for the end of the tick
    gripper: GripperRequest | None  # the request sent this tick; None when none was sent (nothing changed)
    clamps: tuple[str, ...] = ()  # why the target differs from the command: "speed", "range", "lead", "safety: ..."
    time_s: float = 0.0  # when it was sent, on the backend's clock


@dataclass(frozen=True)
class JointLimits:
    """The limits `limit_step` enforces on every target (rad, rad/s)."""

    speed_rad_s: tuple[float, ...] = tuple(UR10E_JOINT_SPEED_RAD_S.tolist())
    range_rad: tuple[float, ...] = tuple(JOINT_LIMIT_RAD.tolist())
    lead_rad: float = 0.1  # how far a target may run ahead of the measured joints


def limit_step(
    command: StepCommand, previous_target: np.ndarray, measured_q: np.ndarray, limits: JointLimits
) -> tuple[np.ndarray, tuple[str, ...]]:
    """(servo target, the names of the limits that changed it) for `command`, given the last target sent and the
    joints as measured."""
    previous = np.asarray(previous_target, float)
    asked = previous + command.joints * command.dt_s if command.mode == "velocity" else command.joints
    clamps = []
    step_max = np.asarray(limits.speed_rad_s) * command.dt_s
    target = np.clip(asked, previous - step_max, previous + step_max)
    if np.any(target != asked):
        clamps.append("speed")
    lead = np.clip(target, measured_q - limits.lead_rad, measured_q + limits.lead_rad)
    if np.any(lead != target):
        clamps.append("lead")
    span = np.asarray(limits.range_rad)
    ranged = np.clip(lead, -span, span)
    if np.any(ranged != lead):
        clamps.append("range")
    return ranged, tuple(clamps)
