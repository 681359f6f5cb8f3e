"""Robotiq 2F-85 with a load cell behind each pad, built with MjSpec, and the gripper's firmware.

The real finger is a four-bar linkage whose pads stay parallel; here each finger is a slide joint, which keeps the
pads parallel and stops them rotating on a point contact. (MuJoCo Menagerie's linkage model of the 2F-85, BSD-2,
fails there: its passive fingertip joint rotates on a point contact and an ellipsoid slips at twice the Coulomb
force; locking the linkage with an extra equality brings slip back to Coulomb only at ~6 N.)
The actuator takes the real POS register (0-255), the firmware emulation below limits its rate to the real SPE range
and sets the force limit from FOR, and stalls are reported as the real OBJ codes (the register maths is
`v2f.robot.gripper_2f85`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from v2f.robot.gripper_2f85 import (
    FLT_ACTION_DELAYED,
    FORCE_RANGE_N,
    OBJ_AT_TARGET,
    OBJ_CONTACT_CLOSING,
    OBJ_CONTACT_OPENING,
    OBJ_MOVING,
    POS_CLOSED,
    POS_OPEN,
    STA_ACTIVE,
    STA_RESET,
    STROKE_M,
    STROKE_PER_COUNT_M,
    TCP_OFFSET_M,
    force_of_for,
    speed_of_spe,
)
from v2f.robot.pads import DEFAULT_PADS, FOAM_STIFFNESS_N_M, PAD_MASS_KG, PadRig, pad_rig
from v2f.robot.ur10e import CONTROL_PERIOD_S
from v2f.sim.ur10e import ROBOT_CONAFFINITY, ROBOT_CONTYPE

PAD_HALF_SIZE_M = (0.011, 0.004, 0.01875)  # 22 mm wide, 8 mm thick, 37.5 mm long (the real pad)
FINGER_MASS_KG = 0.05
PAD_LAYER_TRAVEL_M = 0.004
RIGID_TRAVEL_M = 1e-6
FINGER_STIFFNESS_N_M = 60_000.0  # the worm drive is not back-drivable: a stiff servo
FINGER_DAMPING_N_S_M = 120.0
SIDES: tuple[str, ...] = ("left", "right")


def add_2f85(spec, parent, prefix: str = "", pad_friction: float = 0.3, pads: PadRig | None = None) -> None:
    """Add the gripper under MjSpec site/body `parent` frame (z out of the flange, y the pinch axis), with `pads`
    (the foam layer by default)."""
    pads = pads or pad_rig(DEFAULT_PADS)
    # Rigid pads keep the layer's joint (one qpos layout for every rig) with no travel: its hard stop holds.
    stiffness = 0.0 if pads.rigid else pads.layer_stiffness_n_m
    damping = 2 * np.sqrt((FOAM_STIFFNESS_N_M if pads.rigid else stiffness) * PAD_MASS_KG)  # critical
    travel = RIGID_TRAVEL_M if pads.rigid else PAD_LAYER_TRAVEL_M
    base = parent.add_body(name=prefix + "gripper_base")
    base.gravcomp = 1.0  # part of the arm's payload, which the controller compensates
    base.explicitinertial = True
    base.mass = 0.825
    base.ipos = [0.0, 0.0, 0.05]
    base.inertia = [1.2e-3, 1.2e-3, 8e-4]
    base.add_geom(
        name=prefix + "coupling",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.0375, 0.007, 0],
        pos=[0, 0, 0.007],
        material="robotiq_black",
        contype=0,
        conaffinity=0,
        group=2,
    )
    base.add_geom(
        name=prefix + "housing",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.03, 0.045, 0.042],
        pos=[0, 0, 0.056],
        material="robotiq_black",
        group=2,
        contype=ROBOT_CONTYPE,
        conaffinity=ROBOT_CONAFFINITY,
    )
    base.add_site(name=prefix + "tcp", pos=[0, 0, TCP_OFFSET_M], size=[0.003, 0, 0], group=4)
    for side, sign in zip(SIDES, (1.0, -1.0), strict=True):
        finger = base.add_body(name=prefix + f"{side}_finger", pos=[0, sign * STROKE_M / 2, TCP_OFFSET_M])
        finger.explicitinertial = True
        finger.mass = FINGER_MASS_KG
        finger.ipos = [0, sign * 0.012, -0.03]
        finger.inertia = [2e-5, 2e-5, 5e-6]
        finger.add_joint(
            name=prefix + f"{side}_finger_slide",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, -sign, 0],
            range=[0.0, STROKE_M / 2],
            armature=0.01,
        )
        # The finger plate behind the pad, reaching up to the housing.
        finger.add_geom(
            name=prefix + f"{side}_finger_plate",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.011, 0.005, 0.045],
            pos=[0, sign * 0.017, -0.02],
            material="robotiq_grey",
            contype=0,
            conaffinity=0,
            group=2,
        )
        pad = finger.add_body(name=prefix + f"{side}_pad", pos=[0, sign * PAD_HALF_SIZE_M[1], 0])
        pad.explicitinertial = True
        pad.mass = PAD_MASS_KG
        pad.ipos = [0.0, 0.0, 0.0]
        pad.inertia = [1.5e-6, 1.5e-6, 5e-7]
        # The layer behind the pad (`v2f.robot.pads`). Positive travel compresses it.
        pad.add_joint(
            name=prefix + f"{side}_pad_layer",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, sign, 0],
            range=[0.0, travel],
            stiffness=stiffness,
            damping=damping,
            armature=1e-4,
            solref_limit=[-1e6, -2e3],
        )  # a hard stop: the default limit is soft for a 10 g pad
        pad.add_geom(
            name=prefix + f"{side}_pad",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(PAD_HALF_SIZE_M),
            material="robotiq_pad",
            friction=[pad_friction, 0.005, 0.0001],
            group=2,
            contype=ROBOT_CONTYPE,
            conaffinity=ROBOT_CONAFFINITY,
            priority=1,
            solref=[0.002, 1.0],
            solimp=[0.95, 0.99, 0.001, 0.5, 2.0],
        )
        # Load cell between pad and finger: its z axis points into the grasp, so a squeeze reads positive.
        pad.add_site(
            name=prefix + f"{side}_load_cell",
            pos=[0, sign * (PAD_HALF_SIZE_M[1] + 0.004), 0],
            quat=[np.cos(sign * np.pi / 4), np.sin(sign * np.pi / 4), 0, 0],
            size=[0.004, 0, 0],
            group=4,
        )
        finger.add_geom(
            name=prefix + f"{side}_load_cell_body",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.008, 0.004, 0.008],
            pos=[0, sign * (2 * PAD_HALF_SIZE_M[1] + 0.004), 0],
            material="load_cell",
            contype=0,
            conaffinity=0,
            group=2,
        )
        spec.add_sensor(
            name=prefix + f"{side}_load_cell",
            type=mujoco.mjtSensor.mjSENS_FORCE,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=prefix + f"{side}_load_cell",
        )
    spec.add_exclude(bodyname1=prefix + "left_pad", bodyname2=prefix + "right_pad")
    tendon = spec.add_tendon(name=prefix + "fingers")
    for side in SIDES:
        tendon.wrap_joint(prefix + f"{side}_finger_slide", 0.5)
    coupling = spec.add_equality(
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1=prefix + "left_finger_slide",
        name2=prefix + "right_finger_slide",
        objtype=mujoco.mjtObj.mjOBJ_JOINT,
    )
    coupling.data[:5] = [0.0, 1.0, 0.0, 0.0, 0.0]
    # Position servo on the mean finger travel; ctrl is the POS register. Tendon force splits half to each finger.
    kp, kv = 2 * FINGER_STIFFNESS_N_M, 2 * FINGER_DAMPING_N_S_M
    travel_per_count = STROKE_PER_COUNT_M / 2
    act = spec.add_actuator(name=prefix + "fingers", target=prefix + "fingers", trntype=mujoco.mjtTrn.mjTRN_TENDON)
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    act.gainprm[0] = kp * travel_per_count
    act.biasprm[:3] = [-kp * travel_per_count * POS_OPEN, -kp, -kv]
    act.ctrlrange = [0.0, 255.0]
    act.forcerange = [-2 * FORCE_RANGE_N[1], 2 * FORCE_RANGE_N[1]]


@dataclass
class RobotiqRegisters:
    """The requested registers and the read-only status, as on the real gripper."""

    act: int = 0
    gto: int = 0
    pos_request: int = 0
    speed: int = 255
    force: int = 0
    sta: int = STA_RESET  # or STA_ACTIVE
    obj: int = OBJ_MOVING
    flt: int = 0
    position: int = 0


class RobotiqFirmware:
    """What the gripper's own controller does: ramp POS at the SPE rate, limit the force by FOR, detect objects."""

    def __init__(self, model, data, prefix: str = "") -> None:
        self.model, self.data = model, data
        self.actuator = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + "fingers")
        self.joints = [
            model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + f"{s}_finger_slide")]
            for s in SIDES
        ]
        self.dofs = [
            model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + f"{s}_finger_slide")]
            for s in SIDES
        ]
        self.registers = RobotiqRegisters()
        self._target = float(data.ctrl[self.actuator])
        self._rate = 0.0
        self.chunk = max(1, round(CONTROL_PERIOD_S / model.opt.timestep))  # physics steps per control period
        self.steps = 0  # physics steps run through `run`

    def activate(self) -> None:
        self.registers.act, self.registers.sta = 1, STA_ACTIVE
        self._target = self.actual_pos()

    def request(self, pos: int, speed: int = 255, force: int = 0) -> None:
        """SET POS SPE FOR GTO 1."""
        if self.registers.sta != STA_ACTIVE:
            self.registers.flt = FLT_ACTION_DELAYED
            return
        self.registers.pos_request = int(np.clip(pos, 0, 255))
        self.registers.speed = int(np.clip(speed, 0, 255))
        self.registers.force = int(np.clip(force, 0, 255))
        self.registers.gto = 1
        self.registers.obj = OBJ_MOVING
        self._rate = speed_of_spe(self.registers.speed) / STROKE_PER_COUNT_M  # counts per second
        limit = 2 * force_of_for(self.registers.force)
        self.model.actuator_forcerange[self.actuator] = [-limit, limit]

    def width_m(self) -> float:
        qpos = self.data.qpos
        return STROKE_M - float(qpos[self.joints[0]] + qpos[self.joints[1]])

    def actual_pos(self) -> float:
        return POS_OPEN + (STROKE_M - min(max(self.width_m(), 0.0), STROKE_M)) / STROKE_PER_COUNT_M

    def run(
        self, n_steps: int, step_physics: Callable[[int], None], after_chunk: Callable[[int], None] | None = None
    ) -> None:
        """Advance `n_steps` physics steps by `step_physics(k)`, the firmware ticking at every control-period
        boundary like the device's own loop; `after_chunk(k)` runs after each chunk of k steps."""
        dt = self.model.opt.timestep
        while n_steps > 0:
            k = min(self.chunk - self.steps % self.chunk, n_steps)
            self.step(k * dt)
            step_physics(k)
            self.steps += k
            n_steps -= k
            if after_chunk is not None:
                after_chunk(k)

    def step(self, dt_s: float) -> None:
        """Advance the POS ramp by one control period and update the status registers."""
        r = self.registers
        if r.sta != STA_ACTIVE or not r.gto:
            return
        rate = self._rate
        # Requests beyond the stroke (POS 0-3, 230-255) mean fully open or closed.
        goal = min(max(float(r.pos_request), POS_OPEN), POS_CLOSED)
        step = rate * dt_s
        self._target += min(max(goal - self._target, -step), step)
        self.data.ctrl[self.actuator] = self._target
        actual = self.actual_pos()
        r.position = round(actual)
        moving = abs(float(self.data.qvel[self.dofs[0]])) > 1e-3
        if abs(goal - self._target) > 1e-9 or moving:
            r.obj = OBJ_MOVING
        elif abs(actual - goal) > 2.0:  # short of the (clamped) request: something is in the way
            r.obj = OBJ_CONTACT_CLOSING if goal > actual else OBJ_CONTACT_OPENING
        else:
            r.obj = OBJ_AT_TARGET
