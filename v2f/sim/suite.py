"""The twin as a dm_control environment: a damage-aware grasp for learning agents.

Kept apart as in dm_control's suite: `GraspPhysics` is the twin's physics with its readings and the 2F-85's own
firmware (run once per 2 ms control period, like the device's loop); `DamageAwareGrasp` draws a fruit per episode,
turns actions into step commands (`v2f.robot.command`) that the sim backend's servos and the gripper firmware
execute, and scores lifting the date off the pick stand without crushing it; `load` assembles the
`control.Environment`. Policies for it live in `v2f.control` (the scripted reference grasp in
`v2f.control.scripted`).

Actions are 7 numbers in [-1, 1]: six joint speeds (scaled by `max_joint_speed_rad_s`, integrated into the servo
targets like speedJ) and the POS request, -1 open to +1 closed. The reward lies in [0, 1]; an episode ends early,
with discount 0, when the pads deform the fruit to its bioyield deformation (damage) or the fruit falls off the
stand.
"""

from __future__ import annotations

import collections
import itertools
from dataclasses import asdict, dataclass, field

import mujoco as mj  # dm_control's `mujoco` below is its bindings module
import numpy as np

import v2f.sim  # noqa: F401  (chooses the GL backend before mujoco is imported)
from v2f.errors import InputError
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES, check_group
from v2f.lab.sampling import material_of
from v2f.physics.fruit import FruitBody
from v2f.robot.command import GripperRequest, JointLimits, StepCommand, limit_step
from v2f.robot.gripper_2f85 import POS_CLOSED, POS_OPEN
from v2f.robot.pads import PAD_FRICTION
from v2f.robot.ur10e import CONTROL_PERIOD_S
from v2f.sim.backend import ArmServos
from v2f.sim.config import SceneConfig
from v2f.sim.contact import twin_bioyield_force_n
from v2f.sim.gripper import RobotiqFirmware
from v2f.sim.scene import CAMERAS, SceneIds, Twin, pad_contacts
from v2f.sim.snapshot import make_twin

from dm_control import mujoco  # isort: skip  (after v2f.sim, which sets MUJOCO_GL)
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import rewards
from dm_env import specs

ARM_JOINTS = 6
JOINT_LIMITS = JointLimits()  # the cell's, as `Robot.send_action` applies them
TOUCH_FORCE_N = 0.02  # a pad whose normal force exceeds this holds the fruit
FALLEN_M = 0.02  # the fruit this far below its rest height has left the stand
# Finite bounds of each observation (SI), wide enough for anything the cell can show; a reading beyond them (a joint
# speed in a collision, say) is clipped to them. The arm's joint range is read from the model.
OBSERVATION_BOUNDS: dict[str, tuple[float, float]] = {
    "arm_qvel": (-10.0, 10.0),  # rad/s; the UR10e's joints move at up to 2.1-3.1 rad/s
    "gripper_pos": (0.0, 255.0),  # the 2F-85's position register
    "gripper_object": (0.0, 3.0),  # its OBJ status
    "load_cell_n": (-250.0, 250.0),  # the 2F-85 grips with at most 235 N
    "tcp_pos": (-2.0, 2.0),  # m, base frame; the arm reaches 1.3 m
    "tcp_to_date": (-4.0, 4.0),  # m
    "date_quat": (-1.0, 1.0),
    "date_height_m": (-2.0, 2.0),  # above its rest height; the floor is 0.8 m below the stand
    "fruit_size_m": (0.0, 0.2),
}


@dataclass(frozen=True)
class GraspTaskConfig:
    """The learning task (TOML section [task]); the scene is a `SceneConfig` beside it."""

    cultivars: tuple[str, ...] = CULTIVARS
    hydrations: tuple[str, ...] = HYDRATION_STATES
    control_timestep_s: float = 0.02
    time_limit_s: float = 10.0
    max_joint_speed_rad_s: float = 1.0
    gripper_speed: int = 255  # SPE register of every POS request
    gripper_force: int = 0  # FOR register: the 2F-85's lowest current limit
    lift_height_m: float = 0.03  # full lift reward from here on
    # Full reward below this fraction of the bioyield deformation (about 60 % of the bioyield force, as Hertz's
    # force grows with deformation^1.5), none at bioyield.
    gentle_fraction: float = 0.7
    load_cell_noise_n: float = 0.004
    yaw_jitter_rad: float = 0.0  # random yaw of the fruit on the stand
    pixels: bool = False  # add the left camera's RGB image to the observation
    pixel_width: int = 168
    pixel_height: int = 94

    def __post_init__(self) -> None:
        source = "task"
        if not self.cultivars or not self.hydrations:
            raise InputError(f"{source}: cultivars and hydrations must name known groups, got none")
        for c, h in itertools.product(self.cultivars, self.hydrations):
            check_group(c, h, f"{source}: cultivars and hydrations")
        if self.control_timestep_s < CONTROL_PERIOD_S or self.time_limit_s <= 0:
            raise InputError(f"{source}: control_timestep_s must be >= {CONTROL_PERIOD_S} s and time_limit_s > 0")
        if self.max_joint_speed_rad_s <= 0 or self.lift_height_m <= 0 or not 0 < self.gentle_fraction < 1:
            raise InputError(
                f"{source}: max_joint_speed_rad_s and lift_height_m must be positive, gentle_fraction in (0, 1)"
            )
        if not (0 <= self.gripper_speed <= 255 and 0 <= self.gripper_force <= 255):
            raise InputError(f"{source}: gripper_speed and gripper_force are registers in [0, 255]")


class GraspPhysics(mujoco.Physics):
    """The twin's physics with named readings (SI units; poses in the world frame unless a name says base)."""

    def bind(self, scene: SceneConfig) -> None:
        """Look up the scene's ids and start the gripper firmware; after every (re)load."""
        self.ids = SceneIds(self.model.ptr)
        self.firmware = RobotiqFirmware(self.model.ptr, self.data.ptr)
        self.firmware.activate()
        self.servos = ArmServos(self.model.ptr, self.data.ptr, self.ids)
        self.base = np.asarray(scene.robot_base_m, float)

    def step(self, nstep: int = 1) -> None:
        """Advance `nstep` physics steps, the firmware ramping POS once per control period as on the device."""
        self.firmware.run(nstep, super().step)

    def arm_qpos(self) -> np.ndarray:
        return self.data.qpos[self.ids.arm_qpos].copy()

    def arm_qvel(self) -> np.ndarray:
        return self.data.qvel[self.ids.arm_dofs].copy()

    def tcp_pose_base(self) -> np.ndarray:
        pose = np.eye(4)
        pose[:3, :3] = self.data.site_xmat[self.ids.tcp_site].reshape(3, 3)
        pose[:3, 3] = self.data.site_xpos[self.ids.tcp_site] - self.base
        return pose

    def date_position(self) -> np.ndarray:
        return self.data.xpos[self.ids.date_body].copy()

    def date_quat(self) -> np.ndarray:
        return self.data.xquat[self.ids.date_body].copy()

    def pad_contacts(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return pad_contacts(self.model.ptr, self.data.ptr, self.ids)

    def load_cell_n(self) -> float:
        """The left pad's load cell, noise-free and untared (the squeeze along its axis)."""
        return float(self.data.sensordata[self.ids.load_cell_adr[0] + 2])


@dataclass
class EpisodeFruit:
    """The fruit drawn for an episode, with the truths the reward uses (hidden from the observation)."""

    cultivar: str
    hydration: str
    fruit_seed: int
    width_m: float
    length_m: float
    mass_kg: float
    bioyield_deformation_m: float
    bioyield_force_n: float
    rest_height_m: float = field(repr=False, default=0.0)

    def to_json(self) -> dict:
        return {k: v for k, v in asdict(self).items() if k != "rest_height_m"}


class DamageAwareGrasp(base.Task):
    """Lift the date off the pick stand and hold it, never pressing it to bioyield."""

    def __init__(self, config: GraspTaskConfig, scene: SceneConfig, random=None) -> None:
        super().__init__(random=random)
        self.config, self.scene = config, scene
        self.fruit: EpisodeFruit | None = None
        self.twin: Twin | None = None

    @property
    def _random(self) -> np.random.RandomState:
        return self._task_random

    @_random.setter
    def _random(self, random: np.random.RandomState) -> None:
        """Seeding the task (dm_control at construction, shimmy's and our Gymnasium `reset(seed=...)` later) also
        restarts its fruit stream. Fruits come from their own stream, so that episode lengths (and the noise they
        draw) never change which fruits follow: policies compared at one seed meet the same fruits."""
        self._task_random = random
        self._fruits = np.random.RandomState(random.randint(2**31 - 1))

    # --- episodes ------------------------------------------------------------------------------------------------

    def draw_twin(self) -> Twin:
        """The next fruit of the task's fruit stream: group, then the fruit's own seed."""
        cultivar = str(self._fruits.choice(self.config.cultivars))
        hydration = str(self._fruits.choice(self.config.hydrations))
        seed = int(self._fruits.randint(2**31 - 1))
        return make_twin(self.scene, cultivar, hydration, seed, yaw_jitter_rad=self.config.yaw_jitter_rad)

    def load_twin(self, physics: GraspPhysics, twin: Twin) -> None:
        """Put `twin`'s fruit, calibrated contact and settled state into `physics`. The twin is kept as the
        episode's start (`self.twin`): rendering it shows what the camera sees at the first step."""
        self.twin = twin
        physics.reload_from_xml_string(twin.spec.to_xml(), twin.assets)
        # The XML keeps six significant digits; the calibrated contact goes in exactly.
        physics.model.pair_solref[:] = twin.model.pair_solref
        physics.model.pair_solimp[:] = twin.model.pair_solimp
        what = mj.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mj.mj_stateSize(twin.model, what))
        mj.mj_getState(twin.model, twin.data, state, what)
        mj.mj_setState(physics.model.ptr, physics.data.ptr, state, what)
        physics.forward()
        physics.bind(self.scene)
        sample = twin.date.sample
        body = FruitBody(sample.width_m, sample.length_m, material_of([sample]))
        deformation = float(body.bioyield_deformation_m[0])
        self.fruit = EpisodeFruit(
            sample.cultivar,
            sample.hydration,
            twin.seed,
            sample.width_m,
            sample.length_m,
            float(physics.model.body_mass[physics.ids.date_body]),
            deformation,
            twin_bioyield_force_n(body),
            float(physics.date_position()[2]),
        )
        joint_range = np.asarray(physics.model.jnt_range[physics.ids.arm_joints], float)
        self._bounds = {"arm_qpos": (joint_range[:, 0], joint_range[:, 1])} | {
            name: (np.array([low]), np.array([high])) for name, (low, high) in OBSERVATION_BOUNDS.items()
        }
        self._servo_target = physics.arm_qpos()
        self._request: GripperRequest | None = None
        self.clamps: tuple[str, ...] = ()  # what limited the last action's joint targets
        self._tare_n = physics.load_cell_n()

    def initialize_episode(self, physics: GraspPhysics) -> None:
        self.load_twin(physics, self.draw_twin())
        super().initialize_episode(physics)

    # --- acting --------------------------------------------------------------------------------------------------

    def action_spec(self, physics: GraspPhysics) -> specs.BoundedArray:
        return specs.BoundedArray((ARM_JOINTS + 1,), np.float64, -1.0, 1.0, name="joint_speeds_then_gripper")

    def command(self, action) -> StepCommand:
        """The step command an action stands for: joint speeds (speedJ-like) and the POS request."""
        action = np.clip(np.asarray(action, float), -1.0, 1.0)
        pos = round(POS_OPEN + (action[ARM_JOINTS] + 1.0) / 2.0 * (POS_CLOSED - POS_OPEN))
        return StepCommand(
            action[:ARM_JOINTS] * self.config.max_joint_speed_rad_s,
            "velocity",
            GripperRequest(int(pos), self.config.gripper_speed, self.config.gripper_force),
            self.config.control_timestep_s,
        )

    def before_step(self, action, physics: GraspPhysics) -> None:
        """Act through the sim backend's servos under the same limits as `Robot.send_action`."""
        command = self.command(action)
        target, self.clamps = limit_step(command, self._servo_target, physics.arm_qpos(), JOINT_LIMITS)
        self._servo_target = physics.servos.command(target)
        if command.gripper != self._request:  # a new request resets OBJ on the device: send only changes
            physics.firmware.request(command.gripper.position, command.gripper.speed, command.gripper.force)
            self._request = command.gripper

    # --- observing and scoring -----------------------------------------------------------------------------------

    def deformation_fraction(self, physics: GraspPhysics) -> float:
        """Plate-to-plate deformation of the fruit by the pads, as a fraction of its bioyield deformation."""
        (left, right), _ = physics.pad_contacts()
        return (left + right) / self.fruit.bioyield_deformation_m

    def observation_spec(self, physics: GraspPhysics) -> collections.OrderedDict:
        """Bounded specs, so that Gymnasium bridges (shimmy) get finite Boxes; reading them draws no noise."""
        spec = collections.OrderedDict()
        for name, value in self._readings(physics, load_cell_noise_n=0.0).items():
            low, high = (np.broadcast_to(bound, value.shape) for bound in self._bounds[name])
            spec[name] = specs.BoundedArray(value.shape, np.float64, low, high, name)
        if self.config.pixels:
            shape = (self.config.pixel_height, self.config.pixel_width, 3)
            spec["pixels"] = specs.BoundedArray(shape, np.uint8, 0, 255, name="pixels")
        return spec

    def _readings(self, physics: GraspPhysics, load_cell_noise_n: float) -> collections.OrderedDict:
        """Every observation but the image, clipped to its bounds."""
        tcp = physics.tcp_pose_base()
        date = physics.date_position() - physics.base
        obs = collections.OrderedDict()
        obs["arm_qpos"] = physics.arm_qpos()
        obs["arm_qvel"] = physics.arm_qvel()
        obs["gripper_pos"] = np.array([physics.firmware.actual_pos()])
        obs["gripper_object"] = np.array([float(physics.firmware.registers.obj)])
        obs["load_cell_n"] = np.array([physics.load_cell_n() - self._tare_n + load_cell_noise_n])
        obs["tcp_pos"] = tcp[:3, 3]
        obs["tcp_to_date"] = tcp[:3, :3].T @ (date - tcp[:3, 3])
        obs["date_quat"] = physics.date_quat()
        obs["date_height_m"] = np.array([physics.date_position()[2] - self.fruit.rest_height_m])
        # What the vision pipeline measures on the real cell (Y0 and Z0 across and along the fruit).
        obs["fruit_size_m"] = np.array([self.fruit.width_m, self.fruit.length_m])
        for name, (low, high) in self._bounds.items():
            obs[name] = np.clip(obs[name], low, high)
        return obs

    def get_observation(self, physics: GraspPhysics) -> collections.OrderedDict:
        obs = self._readings(physics, self.random.normal(0.0, self.config.load_cell_noise_n))
        if self.config.pixels:
            obs["pixels"] = physics.render(self.config.pixel_height, self.config.pixel_width, camera_id=CAMERAS[0])
        return obs

    def get_reward(self, physics: GraspPhysics) -> float:
        """gentle x (0.2 reach + 0.8 lift): reach the fruit, lift it held by both pads, far from bioyield."""
        tcp = physics.tcp_pose_base()[:3, 3] + physics.base
        reach = rewards.tolerance(float(np.linalg.norm(physics.date_position() - tcp)), bounds=(0.0, 0.005), margin=0.1)
        _, (left, right) = physics.pad_contacts()
        lift = 0.0
        if min(left, right) > TOUCH_FORCE_N:
            height = float(physics.date_position()[2] - self.fruit.rest_height_m)
            lift = rewards.tolerance(
                height,
                bounds=(self.config.lift_height_m, np.inf),
                margin=self.config.lift_height_m,
                sigmoid="linear",
                value_at_margin=0.0,
            )
        gentle = rewards.tolerance(
            self.deformation_fraction(physics),
            bounds=(0.0, self.config.gentle_fraction),
            margin=1.0 - self.config.gentle_fraction,
            sigmoid="linear",
            value_at_margin=0.0,
        )
        return float(gentle * (0.2 * reach + 0.8 * lift))

    def failure(self, physics: GraspPhysics) -> str | None:
        """Why the episode must end now: "damage" (the fruit reached bioyield), "fallen" (off the stand), or None."""
        if self.deformation_fraction(physics) >= 1.0:
            return "damage"
        if physics.date_position()[2] < self.fruit.rest_height_m - FALLEN_M:
            return "fallen"
        return None

    def get_termination(self, physics: GraspPhysics) -> float | None:
        return 0.0 if self.failure(physics) else None


def load(task: GraspTaskConfig | None = None, scene: SceneConfig | None = None, seed: int = 0) -> control.Environment:
    """The damage-aware grasp as a `dm_env` environment; `seed` draws every fruit and all observation noise."""
    task = task or GraspTaskConfig()
    scene = scene or SceneConfig(pad_friction=PAD_FRICTION)  # the episodes' silicone pads
    grasp = DamageAwareGrasp(task, scene, random=seed)
    twin = grasp.draw_twin()
    physics = GraspPhysics.from_xml_string(twin.spec.to_xml(), twin.assets)
    grasp.load_twin(physics, twin)
    return control.Environment(physics, grasp, time_limit=task.time_limit_s, control_timestep=task.control_timestep_s)


def gripper_action(pos: float) -> float:
    """The action value that requests POS `pos`."""
    return float(np.clip(2.0 * (pos - POS_OPEN) / (POS_CLOSED - POS_OPEN) - 1.0, -1.0, 1.0))
