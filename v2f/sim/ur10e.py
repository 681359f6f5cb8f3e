"""UR10e arm from UR's published DH parameters (`v2f.robot.ur10e`) and dynamics, built with MjSpec.

Each link body sits at the DH frame of the joint before it, so the MuJoCo joint angles are the controller's joint
angles (zeros and directions), and the `attachment_site` at the tool flange is the DH tool frame:
T = prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
"""

from __future__ import annotations

import mujoco
import numpy as np

from v2f.robot.ur10e import JOINT_LIMIT_RAD, JOINT_NAMES, JOINT_TORQUE_LIMIT_NM, dh_link_transform

LINK_NAMES: tuple[str, ...] = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)

# UR's published link masses (kg) and centres of mass in each link's DH frame (m).
LINK_MASS_KG = np.array([7.369, 13.051, 3.989, 2.1, 1.98, 0.615])
LINK_COM_M = np.array(
    [
        [0.021, -0.027, 0.0],
        [0.38, 0.0, 0.158],
        [0.24, 0.0, 0.068],
        [0.0, 0.007, 0.018],
        [0.0, 0.007, 0.018],
        [0.0, 0.0, -0.026],
    ]
)
# Radii of the link housings (m), for visuals, collision capsules and the inertia approximation.
LINK_RADIUS_M = np.array([0.075, 0.075, 0.06, 0.045, 0.045, 0.045])
SERVO_KP = np.array([4000.0, 4000.0, 3500.0, 3200.0, 3200.0, 3200.0])
JOINT_DAMPING = np.array([350.0, 350.0, 200.0, 30.0, 30.0, 30.0])
# Collision bits: robot geoms touch the world and the date (conaffinity 3 there) but not each other.
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1


def _mat_to_quat(rot: np.ndarray) -> list[float]:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(-1))
    return quat.tolist()


def _cylinder_inertia(mass: float, radius: float, length: float) -> list[float]:
    """Diagonal inertia of a solid cylinder along z: an approximation, UR publishes masses and centres only."""
    side = mass * (3 * radius**2 + length**2) / 12.0
    return [side, side, 0.5 * mass * radius**2]


def add_ur10e(parent, prefix: str = "") -> object:
    """Add the arm under MjSpec body `parent`; returns the wrist_3 body, which holds `attachment_site`."""
    body = parent
    for i, (joint_name, link_name) in enumerate(zip(JOINT_NAMES, LINK_NAMES, strict=True)):
        if i == 0:
            pos, rot = np.zeros(3), np.eye(3)
        else:
            pos, rot = dh_link_transform(i - 1)
        body = body.add_body(name=prefix + link_name, pos=pos.tolist(), quat=_mat_to_quat(rot))
        body.gravcomp = 1.0  # the UR controller compensates gravity; without it the servos sag by centimetres
        body.add_joint(
            name=prefix + joint_name,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0.0, 0.0, 1.0],
            range=[-JOINT_LIMIT_RAD[i], JOINT_LIMIT_RAD[i]],
            damping=JOINT_DAMPING[i],
            armature=0.1,
        )
        # The link runs from this joint to the next joint's origin: (a_i, 0, d_i) in this body's frame.
        tip, tip_rot = dh_link_transform(i)
        com = tip + tip_rot @ LINK_COM_M[i]
        length = float(np.linalg.norm(tip)) or 0.1
        body.explicitinertial = True
        body.mass = float(LINK_MASS_KG[i])
        body.ipos = com.tolist()
        body.inertia = _cylinder_inertia(LINK_MASS_KG[i], LINK_RADIUS_M[i], length)
        radius = float(LINK_RADIUS_M[i])
        # Joint housing: a cylinder along the joint axis.
        body.add_geom(
            name=prefix + f"{link_name}_housing",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[radius, radius * 1.1, 0.0],
            material="ur_blue" if i < 3 else "ur_grey",
            group=2,
            contype=0,
            conaffinity=0,
        )
        if np.linalg.norm(tip) > 1e-6:
            body.add_geom(
                name=prefix + f"{link_name}_tube",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0.0, 0.0, 0.0, *tip.tolist()],
                size=[radius * 0.8, 0.0, 0.0],
                material="ur_grey",
                group=2,
                contype=0,
                conaffinity=0,
            )
            body.add_geom(
                name=prefix + f"{link_name}_collision",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0.0, 0.0, 0.0, *tip.tolist()],
                size=[radius, 0.0, 0.0],
                group=3,
                contype=ROBOT_CONTYPE,
                conaffinity=ROBOT_CONAFFINITY,
                rgba=[0.5, 0.5, 0.5, 0.3],
            )
    flange, _ = dh_link_transform(5)
    body.add_site(name=prefix + "attachment_site", pos=flange.tolist(), size=[0.005, 0.005, 0.005], group=4)
    return body


def add_ur10e_servos(spec, prefix: str = "") -> None:
    """Joint position servos with the controller's torque limits; ctrl is the joint angle in rad."""
    for i, name in enumerate(JOINT_NAMES):
        act = spec.add_actuator(name=prefix + name, target=prefix + name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=float(SERVO_KP[i]))
        act.ctrlrange = [-JOINT_LIMIT_RAD[i], JOINT_LIMIT_RAD[i]]
        act.forcerange = [-JOINT_TORQUE_LIMIT_NM[i], JOINT_TORQUE_LIMIT_NM[i]]
