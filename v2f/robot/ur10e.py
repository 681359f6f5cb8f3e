"""The UR10e's kinematics from UR's published DH parameters, in the controller's joint zeros and directions:
T = prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); forward kinematics, the geometric Jacobian and damped least-squares
IK. Also the cell's home pose and the controller's period."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from v2f.robot.so3 import so3_log

JOINT_NAMES: tuple[str, ...] = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
# UR's DH table for the UR10e (m, rad).
DH_D = np.array([0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655])
DH_A = np.array([0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
JOINT_LIMIT_RAD = np.array([2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi])
# Joint torque limits (N m), UR's published maxima for the size-4 (base, shoulder), size-3 (elbow) and size-2 wrists.
JOINT_TORQUE_LIMIT_NM = np.array([330.0, 330.0, 150.0, 56.0, 56.0, 56.0])
CONTROL_PERIOD_S = 0.002  # the e-Series controller's 500 Hz
# The cell's motion limits (its safety configuration, `v2f.hw.safety.SafetyLimits`): a collaborative cell's TCP speed
# (ISO/TS 15066's reduced speed) and joint speeds under half the UR10e's own (120 deg/s base and shoulder, 180 deg/s
# elbow and wrists). The fastest plan the cell's safety layer passes unslowed.
CELL_MAX_TCP_SPEED_M_S = 0.25
CELL_MAX_TCP_ACCEL_M_S2 = 1.0
CELL_MAX_JOINT_SPEED_RAD_S = 1.0
CELL_MAX_JOINT_ACCEL_RAD_S2 = 2.0
# Joint commands are rounded to this step before a backend applies them, so that the last-bit differences of the
# IK's linear algebra under different BLAS kernels never reach the twin's physics. 2^-20 rad (0.95 urad; exact in
# binary) is 50 times finer than the UR10e's repeatability of +-0.05 mm at its 1.3 m reach (~4e-5 rad), and a
# command lies within 1e-15 rad of a rounding boundary with a chance of ~1e-9.
JOINT_COMMAND_QUANTUM_RAD = 2.0**-20
# Home: the TCP at (0.5, -0.05, 0.2) m in the base frame, pointing +x, elbow up (solved with `solve_ik`): out of
# the camera's view, and on the same IK branch as the grasps at the stands.
HOME_Q = np.array([2.0805, -1.9343, 2.7953, -0.861, 0.5097, -1.5708])


def quantize_joint_command(q: ArrayLike) -> np.ndarray:
    """Joint targets on the `JOINT_COMMAND_QUANTUM_RAD` grid (the same numbers on every CPU)."""
    return np.round(np.asarray(q, float) / JOINT_COMMAND_QUANTUM_RAD) * JOINT_COMMAND_QUANTUM_RAD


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


def dh_jacobian(q: ArrayLike) -> np.ndarray:
    """Geometric Jacobian (6x6: linear rows, then angular) of the flange in the base frame."""
    frames = np.asarray(dh_frames(q))
    axes, origins = frames[:6, :3, 2], frames[:6, :3, 3]
    lever = frames[-1, :3, 3] - origins
    linear = np.stack(
        [
            axes[:, 1] * lever[:, 2] - axes[:, 2] * lever[:, 1],
            axes[:, 2] * lever[:, 0] - axes[:, 0] * lever[:, 2],
            axes[:, 0] * lever[:, 1] - axes[:, 1] * lever[:, 0],
        ]
    )
    return np.vstack([linear, axes.T])


def solve_ik(
    target: np.ndarray,
    q_start: ArrayLike,
    tool_offset_m: ArrayLike = (0.0, 0.0, 0.0),
    tolerance_m: float = 1e-5,
    max_iterations: int = 500,
    damping: float = 1e-3,
    max_step_rad: float = 0.2,
) -> np.ndarray:
    """Joint angles that put the tool frame (flange + `tool_offset_m` along the flange axes) at `target` (4x4,
    base frame), by damped least squares from `q_start`; raises ValueError when it does not converge."""
    q = np.asarray(q_start, float).copy()
    offset = np.asarray(tool_offset_m, float)
    for _ in range(max_iterations):
        flange = dh_forward_kinematics(q)
        tool_pos = flange[:3, 3] + flange[:3, :3] @ offset
        error = np.concatenate([target[:3, 3] - tool_pos, so3_log(target[:3, :3] @ flange[:3, :3].T)])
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
