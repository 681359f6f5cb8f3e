"""UR10e arm from UR's published DH parameters and dynamics, built with MjSpec.

Each link body sits at the DH frame of the joint before it, so the MuJoCo joint angles are the controller's joint
angles (zeros and directions), and the `attachment_site` at the tool flange is the DH tool frame:
T = prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

JOINT_NAMES: tuple[str, ...] = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
LINK_NAMES: tuple[str, ...] = (
    "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link",
)  # fmt: skip

# UR's DH table for the UR10e (m, rad).
DH_D = np.array([0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655])
DH_A = np.array([0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
# UR's published link masses (kg) and centres of mass in each link's DH frame (m).
LINK_MASS_KG = np.array([7.369, 13.051, 3.989, 2.1, 1.98, 0.615])
LINK_COM_M = np.array(
    [[0.021, -0.027, 0.0], [0.38, 0.0, 0.158], [0.24, 0.0, 0.068], [0.0, 0.007, 0.018], [0.0, 0.007, 0.018],
     [0.0, 0.0, -0.026]]
)  # fmt: skip
# Radii of the link housings (m), for visuals, collision capsules and the inertia approximation.
LINK_RADIUS_M = np.array([0.075, 0.075, 0.06, 0.045, 0.045, 0.045])
JOINT_LIMIT_RAD = np.array([2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi])
# Joint torque limits (N m), UR's published maxima for the size-4 (base, shoulder), size-3 (elbow) and size-2 wrists.
JOINT_TORQUE_LIMIT_NM = np.array([330.0, 330.0, 150.0, 56.0, 56.0, 56.0])
SERVO_KP = np.array([4000.0, 4000.0, 3500.0, 3200.0, 3200.0, 3200.0])
JOINT_DAMPING = np.array([350.0, 350.0, 200.0, 30.0, 30.0, 30.0])
# Collision bits: robot geoms touch the world and the date (conaffinity 3 there) but not each other.
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def dh_link_transform(index: int) -> tuple[np.ndarray, np.ndarray]:
    """Fixed part Tz(d) Tx(a) Rx(alpha) of joint `index`: translation and rotation matrix."""
    return np.array([DH_A[index], 0.0, DH_D[index]]), _rot_x(DH_ALPHA[index])


def dh_frames(q: ArrayLike) -> list[np.ndarray]:
    """The seven 4x4 DH frames in the base frame: frame i carries joint i+1's axis (its z); the last is the flange."""
    q = np.asarray(q, float)
    frames = [np.eye(4)]
    for i in range(6):
        joint = np.eye(4)
        joint[:3, :3] = _rot_z(q[i])
        fixed = np.eye(4)
        fixed[:3, 3], fixed[:3, :3] = dh_link_transform(i)
        frames.append(frames[-1] @ joint @ fixed)
    return frames


def dh_forward_kinematics(q: ArrayLike) -> np.ndarray:
    """4x4 pose of the tool flange in the base frame, from UR's DH parameters (the controller's getActualTCPPose
    with a zero TCP offset)."""
    return dh_frames(q)[-1]


def _mat_to_quat(rot: np.ndarray) -> list[float]:
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(-1))
    return quat.tolist()


def _cylinder_inertia(mass: float, radius: float, length: float) -> list[float]:
    """Diagonal inertia of a solid cylinder along z: an approximation, UR publishes masses and centres only."""
    side = mass * (3 * radius**2 + length**2) / 12.0
    return [side, side, 0.5 * mass * radius**2]


def add_ur10e(parent, prefix: str = "") -> object:
    """Add the arm under MjSpec body `parent`; returns the wrist_3 body, which holds `attachment_site`."""
    import mujoco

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
    import mujoco

    for i, name in enumerate(JOINT_NAMES):
        act = spec.add_actuator(name=prefix + name, target=prefix + name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=float(SERVO_KP[i]))
        act.ctrlrange = [-JOINT_LIMIT_RAD[i], JOINT_LIMIT_RAD[i]]
        act.forcerange = [-JOINT_TORQUE_LIMIT_NM[i], JOINT_TORQUE_LIMIT_NM[i]]


def dh_jacobian(q: ArrayLike) -> np.ndarray:
    """Geometric Jacobian (6x6: linear rows, then angular) of the flange in the base frame."""
    frames = np.asarray(dh_frames(q))
    axes, origins = frames[:6, :3, 2], frames[:6, :3, 3]
    lever = frames[-1, :3, 3] - origins
    linear = np.stack([axes[:, 1] * lever[:, 2] - axes[:, 2] * lever[:, 1],
                       axes[:, 2] * lever[:, 0] - axes[:, 0] * lever[:, 2],
                       axes[:, 0] * lever[:, 1] - axes[:, 1] * lever[:, 0]])  # fmt: skip
    return np.vstack([linear, axes.T])


def _rotation_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Axis-angle vector that rotates `current` onto `target` (both 3x3, base frame)."""
    delta = target @ current.T
    angle = np.arccos(np.clip((np.trace(delta) - 1.0) / 2.0, -1.0, 1.0))
    if angle < 1e-9:
        return np.zeros(3)
    axis = np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0], delta[1, 0] - delta[0, 1]])
    return axis * angle / (2.0 * np.sin(angle)) if angle < np.pi - 1e-6 else axis


def solve_ik(target: np.ndarray, q_start: ArrayLike, tool_offset_m: ArrayLike = (0.0, 0.0, 0.0),
             tolerance_m: float = 1e-5, max_iterations: int = 500, damping: float = 1e-3,
             max_step_rad: float = 0.2) -> np.ndarray:  # fmt: skip
    """Joint angles that put the tool frame (flange + `tool_offset_m` along the flange axes) at `target` (4x4,
    base frame), by damped least squares from `q_start`; raises ValueError when it does not converge."""
    q = np.asarray(q_start, float).copy()
    offset = np.asarray(tool_offset_m, float)
    for _ in range(max_iterations):
        flange = dh_forward_kinematics(q)
        tool_pos = flange[:3, 3] + flange[:3, :3] @ offset
        error = np.concatenate([target[:3, 3] - tool_pos, _rotation_error(flange[:3, :3], target[:3, :3])])
        if np.linalg.norm(error[:3]) < tolerance_m and np.linalg.norm(error[3:]) < 1e-4:
            return q
        jac = dh_jacobian(q)
        # The tool point moves with the flange's angular velocity: v_tool = v_flange + w x (R offset).
        lever = flange[:3, :3] @ offset
        jac[:3] -= np.cross(lever, jac[3:].T).T
        step = jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(6), error)
        # Small steps keep the linearisation honest far from the target.
        q += step * min(1.0, max_step_rad / max(float(np.abs(step).max()), 1e-12))
        q = np.clip(q, -JOINT_LIMIT_RAD, JOINT_LIMIT_RAD)
    raise ValueError("inverse kinematics did not converge: the pose may be out of reach")
