"""The sim backend: the device protocols implemented on the twin.

One `SimWorld` owns the MuJoCo model and data. Physics advances only through it: blocking arm moves, the clock's
sleep and the gripper firmware all step the same world at the model's time step, so an episode is a pure function
of its seed. The workcell frame is the robot base frame, as on the real controller; the camera's extrinsics are
given in it too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from v2f.robot.camera import Intrinsics
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.interfaces import ArmState, ForceReading, GripperState, Robot, StereoImage
from v2f.robot.planner import joint_trajectory, linear_trajectory
from v2f.robot.ur10e import CONTROL_PERIOD_S, dh_forward_kinematics, quantize_joint_command, solve_ik
from v2f.sim.gripper import RobotiqFirmware
from v2f.sim.render import StereoRenderer, camera_intrinsics
from v2f.sim.scene import CAMERAS, Twin, pad_contacts


@dataclass
class Sample:
    """The world at one recording instant."""

    time_s: float
    qpos: np.ndarray
    load_cell_n: float
    gripper_width_m: float
    penetration_m: tuple[float, float]  # pad-date penetration, left and right
    contact_force_n: tuple[float, float]
    fruit_pose: np.ndarray  # 7: position, quaternion wxyz (world)
    tcp_pose: np.ndarray  # 4x4 (world)
    state: np.ndarray  # mj_getState, full physics


@dataclass
class SimWorld:
    twin: Twin
    seed: int = 0
    record_hz: float = 100.0
    load_cell_noise_n: float = 0.004
    samples: list[Sample] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.model, self.data, self.ids = self.twin.model, self.twin.data, self.twin.ids
        self.firmware = RobotiqFirmware(self.model, self.data)
        self.rng = np.random.default_rng(np.random.SeedSequence(entropy=self.seed, spawn_key=(7,)))
        self.base = np.asarray(self.twin.config.robot_base_m, float)
        self._chunk = self.firmware.chunk
        # Record on control-period boundaries, at (about) record_hz.
        self._record_every = self._chunk * max(1, round(1.0 / (self.record_hz * CONTROL_PERIOD_S)))
        # The arm's joints and servos are contiguous: slices are cheaper than index lists in the control loop.
        self.arm_qpos = slice(self.ids.arm_qpos[0], self.ids.arm_qpos[-1] + 1)
        self.arm_ctrl = slice(self.ids.arm_actuators[0], self.ids.arm_actuators[-1] + 1)
        if (
            list(range(self.model.nq)[self.arm_qpos]) != self.ids.arm_qpos
            or list(range(self.model.nu)[self.arm_ctrl]) != self.ids.arm_actuators
        ):
            raise RuntimeError("the scene's arm joints or servos are not contiguous")
        self._state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._state_size = mujoco.mj_stateSize(self.model, self._state_spec)
        self.record()

    # --- stepping ----------------------------------------------------------------------------------------------

    def step(self, n: int = 1) -> None:
        """Advance n physics steps; the gripper firmware runs once per control period, like a device's own loop."""
        self.firmware.run(n, self._mj_step, self._record_on_schedule)

    def _mj_step(self, k: int) -> None:
        mujoco.mj_step(self.model, self.data, k)

    def _record_on_schedule(self, k: int) -> None:
        if self.firmware.steps % self._record_every < k:
            self.record()

    def advance(self, seconds: float) -> None:
        self.step(max(1, round(seconds / self.model.opt.timestep)))

    def command_arm(self, q: np.ndarray) -> np.ndarray:
        """Set the arm's servo targets (rounded to the command grid); the one place the arm's controls are written.
        Returns the targets applied."""
        q = quantize_joint_command(q)
        self.data.ctrl[self.arm_ctrl] = q
        return q

    # --- measurements --------------------------------------------------------------------------------------------

    def pad_contacts(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(penetration, normal force) of each pad on the date; zeros where they do not touch."""
        return pad_contacts(self.model, self.data, self.ids)

    def load_cell_true_n(self, side: int = 0) -> float:
        return float(self.data.sensordata[self.ids.load_cell_adr[side] + 2])

    def tcp_world(self) -> np.ndarray:
        pose = np.eye(4)
        pose[:3, :3] = self.data.site_xmat[self.ids.tcp_site].reshape(3, 3)
        pose[:3, 3] = self.data.site_xpos[self.ids.tcp_site]
        return pose

    def fruit_pose(self) -> np.ndarray:
        if self.ids.date_body < 0:
            return np.zeros(7)
        return np.concatenate([self.data.xpos[self.ids.date_body], self.data.xquat[self.ids.date_body]])

    def record(self) -> None:
        state = np.empty(self._state_size)
        mujoco.mj_getState(self.model, self.data, state, self._state_spec)
        pen, force = self.pad_contacts()
        self.samples.append(
            Sample(
                float(self.data.time),
                self.data.qpos.copy(),
                self.load_cell_true_n(),
                self.firmware.width_m(),
                pen,
                force,
                self.fruit_pose(),
                self.tcp_world(),
                state,
            )
        )


class SimClock:
    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def now(self) -> float:
        return float(self.world.data.time)

    def sleep(self, seconds: float) -> None:
        self.world.advance(seconds)


class SimArm:
    """Blocking moves like ur_rtde's moveJ / moveL: servo targets every control period, then a settle."""

    settle_tolerance_rad = 2e-3
    settle_timeout_s = 1.0

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.connected = False
        self._target = world.data.qpos[world.ids.arm_qpos].copy()

    def connect(self) -> None:
        self.connected = True

    def disconnect(self) -> None:
        self.connected = False

    def observe(self) -> ArmState:
        w = self.world
        pose = w.tcp_world()
        pose[:3, 3] -= w.base
        return ArmState(w.data.qpos[w.ids.arm_qpos].copy(), pose, float(w.data.time))

    def _servo_to(self, q: np.ndarray) -> None:
        w = self.world
        self._target = w.command_arm(q)
        w.step(w._chunk)

    def _settle(self) -> bool:
        w = self.world
        waited = 0.0
        while waited < self.settle_timeout_s:
            error = np.abs(w.data.qpos[w.arm_qpos] - self._target).max()
            if error < self.settle_tolerance_rad and np.abs(w.data.qvel[w.ids.arm_dofs]).max() < 0.01:
                return True
            w.step(w._chunk)
            waited += CONTROL_PERIOD_S
        return False

    def move_joints(self, q: np.ndarray, speed_rad_s: float, accel_rad_s2: float) -> bool:
        for target in joint_trajectory(self._target.copy(), q, speed_rad_s, accel_rad_s2, CONTROL_PERIOD_S):
            self._servo_to(target)
        return self._settle()

    def move_linear(self, pose: np.ndarray, speed_m_s: float, accel_m_s2: float) -> bool:
        """Straight TCP line (orientation interpolated on the geodesic); False when a waypoint has no IK."""
        start = dh_forward_kinematics(self._target)
        start[:3, 3] += start[:3, :3] @ np.array(TOOL_OFFSET_M)
        try:
            targets = linear_trajectory(
                self._target.copy(),
                start,
                pose,
                speed_m_s,
                accel_m_s2,
                CONTROL_PERIOD_S,
                lambda waypoint, seed: solve_ik(waypoint, seed, tool_offset_m=TOOL_OFFSET_M, max_iterations=50),
            )
        except ValueError:
            return False
        for target in targets:
            self._servo_to(target)
        return self._settle()

    def stop(self) -> None:
        w = self.world
        self._target = w.command_arm(w.data.qpos[w.arm_qpos])


class SimGripper:
    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def connect(self) -> None:
        pass

    def disconnect(self) -> None:
        pass

    def activate(self) -> None:
        self.world.firmware.activate()

    def observe(self) -> GripperState:
        r = self.world.firmware.registers
        return GripperState(r.position, self.world.firmware.width_m(), r.obj, r.flt, float(self.world.data.time))

    def move(self, position: int, speed: int, force: int) -> None:
        self.world.firmware.request(position, speed, force)


class SimLoadCell:
    """The left pad's load cell with the lab's noise (seeded), tare like the real amplifier."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.offset = 0.0

    def connect(self) -> None:
        pass

    def disconnect(self) -> None:
        pass

    def tare(self) -> None:
        self.offset = self.world.load_cell_true_n()

    def observe(self) -> ForceReading:
        noise = self.world.rng.normal(0.0, self.world.load_cell_noise_n)
        return ForceReading(self.world.load_cell_true_n() - self.offset + noise, float(self.world.data.time))


class SimCamera:
    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.renderer = None

    def connect(self) -> None:
        if self.renderer is None:
            self.renderer = StereoRenderer(self.world.twin)

    def disconnect(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def intrinsics(self) -> Intrinsics:
        data = camera_intrinsics(self.world.twin)
        pose = np.asarray(data["extrinsics"][CAMERAS[0]]["camera_to_world"])
        pose[:3, 3] -= self.world.base
        return Intrinsics(
            data["fx"], data["fy"], data["cx"], data["cy"], data["width"], data["height"], data["baseline_m"], pose
        )

    def observe(self) -> StereoImage:
        self.connect()
        r = self.renderer
        return StereoImage(
            r.rgb(CAMERAS[0]), r.rgb(CAMERAS[1]), r.depth(CAMERAS[0]), self.intrinsics(), float(self.world.data.time)
        )


def sim_robot(world: SimWorld) -> Robot:
    return Robot(SimArm(world), SimGripper(world), SimLoadCell(world), SimCamera(world), SimClock(world))
