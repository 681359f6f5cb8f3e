"""Factories that assemble the twin: world (floor, table, stands, lights, stereo pair), arm, gripper and date.

`build_spec` returns an MjSpec and its in-memory assets; `Twin` compiles it, calibrates the pad-date contact to the
fruit (see `contact.py`) and keeps the ids the rest of the project reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

import v2f.sim  # noqa: F401  (chooses the GL backend before mujoco is imported)
from v2f.lab.sampling import FruitSample, material_of
from v2f.physics.fruit import FruitBody
from v2f.robot.gripper_2f85 import POS_OPEN
from v2f.robot.pads import pad_rig
from v2f.robot.ur10e import HOME_Q, JOINT_NAMES, dh_link_transform
from v2f.sim import gripper as robotiq
from v2f.sim import ur10e
from v2f.sim.config import SceneConfig
from v2f.sim.contact import ContactCalibration, calibrate_contact, twin_bioyield_force_n
from v2f.sim.date_mesh import APPEARANCES, DateMesh, flatten_contacts, make_date_mesh

DATE_BODY = "date"
DATE_VISUAL = "date_visual"
DATE_COLLISION = "date_collision"
CAMERAS: tuple[str, ...] = ("zed_left", "zed_right")
WORLD_CONAFFINITY = 3  # world and date geoms collide with each other and with the robot
OPERATING_FRACTION_OF_BIOYIELD = 0.9


@dataclass
class DateInstance:
    """A fruit placed in the scene: its hidden truth, its mesh and where it lies."""

    sample: FruitSample
    mesh: DateMesh
    position_m: np.ndarray  # body origin in the world
    yaw_rad: float = 0.0
    set_per_side_m: float = 0.0  # residual flattening shown by the mesh


def look_at_quat(position: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """MuJoCo camera orientation (looks along its -z, x to the right of the image) towards `target`."""
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, float))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rot = np.stack([right, up, -forward], axis=1)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(-1))
    return quat


def _materials(spec) -> None:
    def material(name: str, rgba, specular=0.3, shininess=0.3, reflectance=0.0, texture=None, texrepeat=None):
        mat = spec.add_material(
            name=name, rgba=list(rgba), specular=specular, shininess=shininess, reflectance=reflectance
        )
        if texture:
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture
        if texrepeat:
            mat.texrepeat = list(texrepeat)

    spec.add_texture(
        name="floor",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.32, 0.33, 0.35],
        rgb2=[0.28, 0.29, 0.31],
        width=256,
        height=256,
    )
    spec.add_texture(
        name="table",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT,
        rgb1=[0.80, 0.78, 0.74],
        rgb2=[0.80, 0.78, 0.74],
        mark=mujoco.mjtMark.mjMARK_RANDOM,
        markrgb=[0.70, 0.68, 0.64],
        random=0.05,
        width=512,
        height=512,
    )
    material("floor", [1, 1, 1, 1], texture="floor", texrepeat=[8, 8])
    material("table", [1, 1, 1, 1], specular=0.1, shininess=0.1, texture="table", texrepeat=[2, 2])
    material("stand", [0.93, 0.93, 0.92, 1], specular=0.2)
    material("ur_blue", [0.49, 0.68, 0.80, 1], specular=0.5, shininess=0.3)
    material("ur_grey", [0.82, 0.82, 0.82, 1], specular=0.5, shininess=0.3)
    material("robotiq_black", [0.10, 0.10, 0.10, 1], specular=0.3)
    material("robotiq_grey", [0.45, 0.45, 0.47, 1], specular=0.4)
    material("robotiq_pad", [0.19, 0.19, 0.19, 1], specular=0.1)
    material("load_cell", [0.75, 0.75, 0.78, 1], specular=0.6, shininess=0.6)


def _world(spec, config: SceneConfig, rng: np.random.Generator) -> None:
    world = spec.worldbody
    h = config.table_height_m
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.1],
        material="floor",
        conaffinity=WORLD_CONAFFINITY,
    )
    table = world.add_body(name="table", pos=[0.45, 0.0, h])
    table.add_geom(
        name="table_top",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.6, 0.5, 0.02],
        pos=[0, 0, -0.02],
        material="table",
        conaffinity=WORLD_CONAFFINITY,
    )
    for sx in (-1, 1):
        for sy in (-1, 1):
            table.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.025, 0.025, h / 2 - 0.02],
                pos=[sx * 0.55, sy * 0.45, -h / 2 - 0.02],
                material="ur_grey",
            )
    for name, (x, y) in (("pick_stand", config.pick_stand_m), ("place_stand", config.place_stand_m)):
        stand = world.add_body(name=name, pos=[x, y, h])
        half = [config.stand_length_m / 2, config.stand_width_m / 2, config.stand_height_m / 2]
        stand.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=half,
            pos=[0, 0, half[2]],
            material="stand",
            friction=[config.stand_friction, 0.005, 0.0001],
            conaffinity=WORLD_CONAFFINITY,
        )
        stand.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.03, 0.03, 0.002],
            pos=[0, 0, 0.002],
            material="stand",
            conaffinity=WORLD_CONAFFINITY,
        )
    jitter = 1.0 + config.light_jitter * rng.uniform(-1, 1, 2)
    world.add_light(
        name="key",
        pos=[0.9, -0.6, 2.2],
        dir=[-0.25, 0.3, -1.0],
        diffuse=[0.75 * jitter[0]] * 3,
        specular=[0.3] * 3,
        castshadow=config.shadows,
    )
    world.add_light(
        name="fill",
        pos=[0.3, 0.8, 2.0],
        dir=[0.1, -0.35, -1.0],
        diffuse=[0.35 * jitter[1]] * 3,
        specular=[0.1] * 3,
        castshadow=False,
    )
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.2, 0.2, 0.2]
    _stereo_pair(spec, config, rng)


def camera_pose(config: SceneConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Position and MuJoCo quaternion of the stereo rig's middle, with the configured jitter."""
    position = np.asarray(config.camera_position_m, float) + config.camera_jitter_m * rng.uniform(-1, 1, 3)
    target = np.asarray(config.camera_target_m, float)
    return position, look_at_quat(position, target, np.asarray(config.camera_up_m, float))


def _stereo_pair(spec, config: SceneConfig, rng: np.random.Generator) -> None:
    position, quat = camera_pose(config, rng)
    rig = spec.worldbody.add_body(name="zed", pos=position.tolist(), quat=quat.tolist())
    w, hgt = config.camera_width, config.camera_height
    pixel_m = 1e-6  # a nominal pixel pitch: only the focal length in pixels matters to the projection
    for name, sign in zip(CAMERAS, (-1.0, 1.0), strict=True):
        cam = rig.add_camera(name=name, pos=[sign * config.camera_baseline_m / 2, 0, 0])
        cam.resolution = [w, hgt]
        cam.sensor_size = [w * pixel_m, hgt * pixel_m]
        cam.focal_pixel = [config.camera_fx, config.camera_fy]
        cam.principal_pixel = [config.camera_cx - w / 2, config.camera_cy - hgt / 2]
    spec.visual.global_.offwidth = max(w, 640)
    spec.visual.global_.offheight = max(hgt, 480)
    spec.visual.quality.shadowsize = 2048 if config.shadows else 0


def add_date(spec, assets: dict[str, bytes], date: DateInstance, config: SceneConfig) -> None:
    """The date as a free body: a textured visual mesh, and an ellipsoid for contacts (smooth for the solver)."""
    mesh = flatten_contacts(date.mesh, date.set_per_side_m)
    assets["date.obj"] = mesh.to_obj()
    assets["date.png"] = mesh.texture_png()
    look = APPEARANCES[date.sample.cultivar]
    spec.add_mesh(name="date", file="date.obj")
    spec.add_texture(
        name="date",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        file="date.png",
        colorspace=mujoco.mjtColorSpace.mjCOLORSPACE_SRGB,
    )
    mat = spec.add_material(name="date", specular=look.specular, shininess=look.shininess)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "date"
    half_yaw = date.yaw_rad / 2
    body = spec.worldbody.add_body(
        name=DATE_BODY, pos=date.position_m.tolist(), quat=[np.cos(half_yaw), 0, 0, np.sin(half_yaw)]
    )
    body.add_freejoint(name="date_free")
    # Inertia of the solid ellipsoid of the mesh's extents; the mass is the fruit's (volume x density).
    a, b, c = mesh.length_m / 2, mesh.width_m / 2, mesh.thickness_m / 2
    m = date.sample.mass_kg * config.density_scale
    body.explicitinertial = True
    body.mass = m
    body.ipos = [0.0, 0.0, 0.0]  # MjSpec otherwise takes the body's own position as the centre of mass
    body.inertia = [m * (b**2 + c**2) / 5, m * (a**2 + c**2) / 5, m * (a**2 + b**2) / 5]
    body.add_geom(
        name=DATE_VISUAL,
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="date",
        material="date",
        contype=0,
        conaffinity=0,
        group=1,
        density=0,
    )
    body.add_geom(
        name=DATE_COLLISION,
        type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
        size=[a, b, c],
        group=3,
        rgba=[0.8, 0.3, 0.1, 0.4],
        density=0,
        friction=[config.stand_friction, 0.005, 0.0001],
        conaffinity=WORLD_CONAFFINITY,
    )


def build_spec(config: SceneConfig, date: DateInstance | None, rng: np.random.Generator):
    """The assembled scene as (MjSpec, assets)."""
    spec = mujoco.MjSpec()
    spec.modelname = "v2f_twin"
    spec.compiler.degree = False
    spec.option.timestep = config.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = config.impratio
    assets: dict[str, bytes] = {}
    _materials(spec)
    _world(spec, config, rng)
    base = spec.worldbody.add_body(name="ur10e_base", pos=list(config.robot_base_m))
    base.add_geom(
        name="ur10e_base_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.095, 0.045, 0],
        pos=[0, 0, 0.045],
        material="ur_grey",
        contype=0,
        conaffinity=0,
        group=2,
    )
    wrist = ur10e.add_ur10e(base)
    spec.add_exclude(bodyname1="table", bodyname2="shoulder_link")
    ur10e.add_ur10e_servos(spec)
    flange = wrist.add_body(name="flange", pos=dh_link_transform(5)[0].tolist())
    robotiq.add_2f85(spec, flange, pad_friction=config.pad_friction, pads=pad_rig(config.pads))
    if date is not None:
        add_date(spec, assets, date, config)
        for side in robotiq.SIDES:
            spec.add_exclude(bodyname1=f"{side}_pad", bodyname2=DATE_BODY)
            spec.add_pair(
                name=f"{side}_pad_date",
                geomname1=f"{side}_pad",
                geomname2=DATE_COLLISION,
                condim=4,
                friction=[config.pad_friction, config.pad_friction, 0.002, 0.0001, 0.0001],
            )
    key = spec.add_key(name="home")
    key.qpos = _home_qpos(date)
    key.ctrl = [*HOME_Q.tolist(), POS_OPEN]
    spec.assets = assets
    return spec, assets


def _home_qpos(date: DateInstance | None) -> list[float]:
    qpos = [*HOME_Q.tolist(), 0.0, 0.0, 0.0, 0.0]  # arm, then per side the finger slide and the pad layer
    if date is not None:
        half_yaw = date.yaw_rad / 2
        qpos += [*date.position_m.tolist(), np.cos(half_yaw), 0.0, 0.0, np.sin(half_yaw)]
    return qpos


def place_date_on_stand(
    sample: FruitSample,
    config: SceneConfig,
    rng: np.random.Generator,
    yaw_jitter_rad: float = 0.0,
    smooth: bool = False,
) -> DateInstance:
    """A new date mesh for `sample`, lying along the pick stand (length along x), resting on its top."""
    mesh = make_date_mesh(sample.width_m, sample.length_m, APPEARANCES[sample.cultivar], rng, smooth=smooth)
    x, y = config.pick_stand_m
    z = config.table_height_m + config.stand_height_m + mesh.thickness_m / 2 + 2e-4
    return DateInstance(sample, mesh, np.array([x, y, z]), yaw_rad=yaw_jitter_rad * rng.uniform(-1, 1))


@dataclass
class Twin:
    """A compiled scene with its calibrated fruit contact; `reset()` returns it to the home keyframe."""

    config: SceneConfig
    date: DateInstance | None
    seed: int = 0
    calibration: ContactCalibration | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        self.spec, self.assets = build_spec(self.config, self.date, rng)
        self.model = self.spec.compile()
        if self.date is not None:
            self.calibration = self._calibrate_contact()
        self.data = mujoco.MjData(self.model)
        self.ids = SceneIds(self.model)
        self.reset()

    def _calibrate_contact(self) -> ContactCalibration:
        """Fit the pad-date contact to the fruit's loading curve, then write it into both contact pairs."""
        sample = self.date.sample
        fruit = FruitBody(sample.width_m, sample.length_m, material_of([sample]))
        pad = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "left_pad")
        body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, DATE_BODY)
        invweight = float(self.model.body_invweight0[pad, 0] + self.model.body_invweight0[body, 0])
        # The operating range: from a light touch to the envelope's ceiling, 90 % of the bioyield force.
        bioyield_force = twin_bioyield_force_n(fruit)
        force_range = (min(0.05, 0.2 * bioyield_force), OPERATING_FRACTION_OF_BIOYIELD * bioyield_force)
        calibration = calibrate_contact(fruit, invweight, force_range, self.config.timestep_s)
        # Into the spec for export, and into the compiled model so it needs no second compile.
        for pair in self.spec.pairs:
            pair.solref = calibration.solref
            pair.solimp = calibration.solimp
        self.model.pair_solref[:] = calibration.solref
        self.model.pair_solimp[:] = calibration.solimp
        return calibration

    def reset(self) -> None:
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        mujoco.mj_forward(self.model, self.data)

    def set_arm_home(self, q: np.ndarray) -> None:
        """Put the arm at rest at joints `q`, its servos holding them, and make them the home keyframe's: a layout
        whose home is not HOME_Q (the fruit, already settled, stays as it lies)."""
        q = [float(v) for v in q]
        for joint, (qpos, dof, actuator) in enumerate(
            zip(self.ids.arm_qpos, self.ids.arm_dofs, self.ids.arm_actuators, strict=True)
        ):
            self.model.key_qpos[0, qpos] = self.data.qpos[qpos] = q[joint]
            self.model.key_ctrl[0, actuator] = self.data.ctrl[actuator] = q[joint]
            self.data.qvel[dof] = 0.0
        mujoco.mj_forward(self.model, self.data)


def pad_contacts(model, data, ids: SceneIds) -> tuple[tuple[float, float], tuple[float, float]]:
    """(penetration, normal force) of each pad on the date, left and right; zeros where they do not touch."""
    pen, force = [0.0, 0.0], [0.0, 0.0]
    if ids.date_collision < 0:
        return (0.0, 0.0), (0.0, 0.0)
    wrench = np.zeros(6)
    for k in range(data.ncon):
        c = data.contact[k]
        pair = {int(c.geom1), int(c.geom2)}
        for side in (0, 1):
            if pair == {ids.pads[side], ids.date_collision}:
                mujoco.mj_contactForce(model, data, k, wrench)
                pen[side] = max(pen[side], float(-c.dist))
                force[side] += float(wrench[0])
    return (pen[0], pen[1]), (force[0], force[1])


class SceneIds:
    """Name -> index lookups the controller and the renderer need, resolved once."""

    def __init__(self, model) -> None:
        def find(kind, name: str) -> int:
            index = mujoco.mj_name2id(model, kind, name)
            if index < 0:
                raise KeyError(f"scene has no {kind.name} named {name!r}")
            return index

        obj = mujoco.mjtObj
        self.arm_joints = [find(obj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        self.arm_qpos = [int(model.jnt_qposadr[j]) for j in self.arm_joints]
        self.arm_dofs = [int(model.jnt_dofadr[j]) for j in self.arm_joints]
        self.arm_actuators = [find(obj.mjOBJ_ACTUATOR, n) for n in JOINT_NAMES]
        self.gripper_actuator = find(obj.mjOBJ_ACTUATOR, "fingers")
        self.attachment_site = find(obj.mjOBJ_SITE, "attachment_site")
        self.tcp_site = find(obj.mjOBJ_SITE, "tcp")
        self.pads = [find(obj.mjOBJ_GEOM, f"{s}_pad") for s in robotiq.SIDES]
        self.pad_bodies = [find(obj.mjOBJ_BODY, f"{s}_pad") for s in robotiq.SIDES]
        self.load_cells = [find(obj.mjOBJ_SENSOR, f"{s}_load_cell") for s in robotiq.SIDES]
        self.load_cell_adr = [int(model.sensor_adr[s]) for s in self.load_cells]
        self.cameras = [find(obj.mjOBJ_CAMERA, n) for n in CAMERAS]
        has_date = mujoco.mj_name2id(model, obj.mjOBJ_BODY, DATE_BODY) >= 0
        self.date_body = find(obj.mjOBJ_BODY, DATE_BODY) if has_date else -1
        self.date_visual = find(obj.mjOBJ_GEOM, DATE_VISUAL) if has_date else -1
        self.date_collision = find(obj.mjOBJ_GEOM, DATE_COLLISION) if has_date else -1
