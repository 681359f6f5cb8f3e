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
from v2f.robot.interfaces import ArmState, ForceReading, GripperState, Robot, StereoImage
from v2f.robot.ur10e import CONTROL_PERIOD_S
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


class ArmServos:
    """The twin arm's position servos: the one place that writes the arm's controls, for the sim backend and the
    dm_env task alike. Targets go in as computed: the kinematics give them the same bits on every CPU, so they
    need no rounding (docs/twin.md)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, ids) -> None:
        self.data = data
        # The arm's joints and servos are contiguous: slices are cheaper than index lists in the control loop.
        self.qpos = slice(ids.arm_qpos[0], ids.arm_qpos[-1] + 1)
        self.dofs = slice(ids.arm_dofs[0], ids.arm_dofs[-1] + 1)
        self.ctrl = slice(ids.arm_actuators[0], ids.arm_actuators[-1] + 1)
        if (
            list(range(model.nq)[self.qpos]) != ids.arm_qpos
            or list(range(model.nv)[self.dofs]) != ids.arm_dofs
            or list(range(model.nu)[self.ctrl]) != ids.arm_actuators
        ):
            raise RuntimeError("the scene's arm joints or servos are not contiguous")

    def command(self, q_rad: np.ndarray) -> np.ndarray:
        """Set the servo targets; returns the targets applied."""
        q = np.array(q_rad, float)
        self.data.ctrl[self.ctrl] = q
        return q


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
        self.base = np.asarray(self.twin.config.robot_base_m, float)
        self._chunk = self.firmware.chunk
        # Record on control-period boundaries, at (about) record_hz.
        self._record_every = self._chunk * max(1, round(1.0 / (self.record_hz * CONTROL_PERIOD_S)))
        self.servos = ArmServos(self.model, self.data, self.ids)
        self.arm_qpos, self.arm_dofs = self.servos.qpos, self.servos.dofs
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

    # --- measurements --------------------------------------------------------------------------------------------

    def pad_contacts(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(penetration, normal force) of each pad on the date; zeros where they do not touch."""
        return pad_contacts(self.model, self.data, self.ids)

    def load_cell_true_n(self, side: int = 0) -> float:
        return float(self.data.sensordata[self.ids.load_cell_adr[side] + 2])

    def mujoco_warnings(self) -> int:
        """How many warnings MuJoCo raised in this world (an unstable contact's huge QACC among them): a sound episode
        has none."""
        return int(sum(self.data.warning[i].number for i in range(len(self.data.warning))))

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
    """The arm's servos, one target per control period (like ur_rtde's servoJ)."""

    period_s = CONTROL_PERIOD_S

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.connected = False

    def connect(self) -> None:
        self.connected = True

    def disconnect(self) -> None:
        self.connected = False

    def observe(self) -> ArmState:
        w = self.world
        pose = w.tcp_world()
        pose[:3, 3] -= w.base
        return ArmState(w.data.qpos[w.arm_qpos].copy(), w.data.qvel[w.arm_dofs].copy(), pose, float(w.data.time))

    def servo(self, q_target_rad: np.ndarray, dt_s: float) -> tuple[np.ndarray, tuple[str, ...]]:
        sent = self.world.servos.command(q_target_rad)
        self.world.advance(dt_s)
        return sent, ()

    def stop(self) -> None:
        w = self.world
        w.servos.command(w.data.qpos[w.arm_qpos])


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
    """The left pad's load cell with the lab's noise, tare like the real amplifier. The amplifier samples once per
    control period; a reading is the latest sample, its noise a function of the world's seed and the sample's index
    alone. So reading it more often (a recorder beside the controller) changes nothing the controller sees."""

    sample_period_s = CONTROL_PERIOD_S

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.offset = 0.0
        self._key = np.random.SeedSequence(entropy=world.seed, spawn_key=(7,)).generate_state(2, np.uint64)

    def connect(self) -> None:
        pass

    def disconnect(self) -> None:
        pass

    def tare(self) -> None:
        self.offset = self.world.load_cell_true_n()

    def observe(self) -> ForceReading:
        sample = int(round(self.world.data.time / self.sample_period_s, 6))  # the sample taken at or before now
        noise = np.random.Generator(np.random.Philox(key=self._key, counter=sample)).normal(
            0.0, self.world.load_cell_noise_n
        )
        return ForceReading(self.world.load_cell_true_n() - self.offset + noise, float(self.world.data.time))


class SimCamera:
    """The ZED-like pair over a twin's current state: rendered RGB for both eyes, metric depth for the left."""

    def __init__(self, twin: Twin) -> None:
        self.twin = twin
        self.renderer = None

    def connect(self) -> None:
        if self.renderer is None:
            self.renderer = StereoRenderer(self.twin)

    def disconnect(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def intrinsics(self) -> Intrinsics:
        data = camera_intrinsics(self.twin)
        pose = np.asarray(data["extrinsics"][CAMERAS[0]]["camera_to_world"])
        pose[:3, 3] -= np.asarray(self.twin.config.robot_base_m, float)
        return Intrinsics(
            data["fx"], data["fy"], data["cx"], data["cy"], data["width"], data["height"], data["baseline_m"], pose
        )

    def observe(self, left_only: bool = False) -> StereoImage:
        self.connect()
        r = self.renderer
        right, depth = (None, None) if left_only else (r.rgb(CAMERAS[1]), r.depth(CAMERAS[0]))
        return StereoImage(r.rgb(CAMERAS[0]), right, depth, self.intrinsics(), float(self.twin.data.time))


def sim_robot(world: SimWorld) -> Robot:
    return Robot(SimArm(world), SimGripper(world), SimLoadCell(world), SimCamera(world.twin), SimClock(world))
