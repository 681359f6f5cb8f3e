"""The UR10e's kinematics from UR's published DH parameters, in the controller's joint zeros and directions:
T = prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); forward kinematics and closed-form IK, both in plain Python floats
and libm, so that they give the same bits under every BLAS kernel and numpy SIMD dispatch. Also the cell's home pose
and the controller's period."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

JOINT_NAMES: tuple[str, ...] = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
# UR's DH table for the UR10e (m, rad).
DH_D = np.array([0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655])
DH_A = np.array([0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
# Their cosines and sines, exact: a quarter turn's cosine is 0, not libm's 6e-17.
DH_COS_ALPHA = (0.0, 1.0, 1.0, 0.0, 0.0, 1.0)
DH_SIN_ALPHA = (1.0, 0.0, 0.0, 1.0, -1.0, 0.0)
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
# The UR10e's own limits, as UR publishes them (e-Series datasheet and user manual; hw/README.md): the RTDE rates
# of the controller, joint speeds of 120 deg/s at the size-4 joints (the tightest, so the bound for one limit over
# every joint) and a 1 m/s tool. UR publishes no acceleration maximum: the bounds are stated, 5x the cell's.
UR10E_RTDE_FREQUENCIES_HZ = (125.0, 500.0)
UR10E_MAX_JOINT_SPEED_RAD_S = 2.0 * math.pi / 3.0
UR10E_MAX_TCP_SPEED_M_S = 1.0
UR10E_MAX_JOINT_ACCEL_RAD_S2 = 5.0 * CELL_MAX_JOINT_ACCEL_RAD_S2
UR10E_MAX_TCP_ACCEL_M_S2 = 5.0 * CELL_MAX_TCP_ACCEL_M_S2
UR10E_REACH_M = 1.3


@dataclass(frozen=True)
class CellLimits:
    """A cell's motion limits: what `+fast` moves at, and what its safety layer (`v2f.hw.safety`) lets through."""

    name: str
    tcp_speed_m_s: float
    tcp_accel_m_s2: float
    joint_speed_rad_s: float
    joint_accel_rad_s2: float


# A fenced cell (guarded, no one inside while it runs) may move at the UR10e's own limits. It keeps 20 % below them:
# the servos overshoot a plan by their tracking error, and a target at the limit would trip the controller's own
# safety system (a protective stop) where the plan leaves none.
FENCED_MARGIN = 0.8
CELL_PRESETS = {
    "collaborative": CellLimits(
        "collaborative",
        CELL_MAX_TCP_SPEED_M_S,
        CELL_MAX_TCP_ACCEL_M_S2,
        CELL_MAX_JOINT_SPEED_RAD_S,
        CELL_MAX_JOINT_ACCEL_RAD_S2,
    ),
    "fenced": CellLimits(
        "fenced",
        FENCED_MARGIN * UR10E_MAX_TCP_SPEED_M_S,
        FENCED_MARGIN * UR10E_MAX_TCP_ACCEL_M_S2,
        FENCED_MARGIN * UR10E_MAX_JOINT_SPEED_RAD_S,
        FENCED_MARGIN * UR10E_MAX_JOINT_ACCEL_RAD_S2,
    ),
}
DEFAULT_CELL = "collaborative"
# Home: the TCP at (0.6, 0.0, 0.12) m in the base frame, pointing +x, elbow up, midway between the stands and 8 cm
# short of where the arm enters the camera's view (`v2f.sim.layout` checks both); on the same IK branch as the
# grasps at the stands. (The first layout's home, 0.5 m out and 0.2 m up, was 0.3 m from the stands: 1.6 s more per
# cycle at the collaborative cell's 0.25 m/s, experiments/layout.toml.)
HOME_Q = np.array([2.5808, -1.4002, 2.663, -1.2628, 1.01, -1.5708])
FAR_HOME_Q = np.array([2.0805, -1.9343, 2.7953, -0.861, 0.5097, -1.5708])
HOME_POSES = {"near": HOME_Q, "far": FAR_HOME_Q}  # the layouts a campaign compares (`homes`)
DEFAULT_HOME = "near"
# IK: how far past [-1, 1] a cosine may round before the pose counts as out of reach, the sine of joint 5 below
# which the wrist is singular, and the residual the solution is checked against (m, and rotation matrix entries).
IK_DOMAIN_SLACK = 1e-12
WRIST_SINGULAR_SIN = 1e-9
IK_CHECK_M = 1e-9

Matrix4 = tuple[tuple[float, float, float, float], ...]
_IDENTITY: Matrix4 = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def _link(index: int, angle_rad: float) -> Matrix4:
    """Rz(angle) Tz(d) Tx(a) Rx(alpha) of joint `index`, in closed form."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    ca, sa = DH_COS_ALPHA[index], DH_SIN_ALPHA[index]
    a, d = float(DH_A[index]), float(DH_D[index])
    return (
        (c, -s * ca, s * sa, a * c),
        (s, c * ca, -c * sa, a * s),
        (0.0, sa, ca, d),
        (0.0, 0.0, 0.0, 1.0),
    )


def _compose(x: Matrix4, y: Matrix4) -> Matrix4:
    """x @ y for rigid transforms, in plain floats: the same bits under every BLAS kernel and SIMD dispatch."""
    rows = []
    for i in range(3):
        xi = x[i]
        rows.append(
            tuple(xi[0] * y[0][j] + xi[1] * y[1][j] + xi[2] * y[2][j] + (xi[3] if j == 3 else 0.0) for j in range(4))
        )
    return (*rows, (0.0, 0.0, 0.0, 1.0))


def _invert(x: Matrix4) -> Matrix4:
    """The inverse of a rigid transform: R^T and -R^T p."""
    rows = []
    for i in range(3):
        column = (x[0][i], x[1][i], x[2][i])
        rows.append((*column, -(column[0] * x[0][3] + column[1] * x[1][3] + column[2] * x[2][3])))
    return (*rows, (0.0, 0.0, 0.0, 1.0))


def _as_tuple(matrix: ArrayLike) -> Matrix4:
    m = np.asarray(matrix, float)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ValueError(f"a pose must be a finite 4x4 transform, got shape {m.shape}")
    return tuple(tuple(float(v) for v in row) for row in m)


def dh_link_transform(index: int) -> tuple[np.ndarray, np.ndarray]:
    """Fixed part Tz(d) Tx(a) Rx(alpha) of joint `index`: translation and rotation matrix."""
    fixed = np.array(_link(index, 0.0))
    return fixed[:3, 3].copy(), fixed[:3, :3].copy()


def dh_frames(q: ArrayLike) -> list[np.ndarray]:
    """The seven 4x4 DH frames in the base frame: frame i carries joint i+1's axis (its z); the last is the flange."""
    angles = [float(v) for v in np.asarray(q, float).reshape(6)]
    frames = [_IDENTITY]
    for i, angle in enumerate(angles):
        frames.append(_compose(frames[-1], _link(i, angle)))
    return [np.array(frame) for frame in frames]


def dh_forward_kinematics(q: ArrayLike) -> np.ndarray:
    """4x4 pose of the tool flange in the base frame, from UR's DH parameters (the controller's getActualTCPPose
    with a zero TCP offset)."""
    angles = [float(v) for v in np.asarray(q, float).reshape(6)]
    pose = _link(0, angles[0])
    for i in range(1, 6):
        pose = _compose(pose, _link(i, angles[i]))
    return np.array(pose)


def tool_pose(q: ArrayLike, tool_offset_m: ArrayLike) -> np.ndarray:
    """4x4 pose of the tool frame (the flange moved by `tool_offset_m` along its own axes) at joints `q`: the one
    definition of the TCP from joints, for the planners, the safety layer, the recorder and the emulator."""
    pose = dh_forward_kinematics(q)
    r = pose[:3, :3]
    ox, oy, oz = (float(v) for v in np.asarray(tool_offset_m, float).reshape(3))
    pose[:3, 3] = pose[:3, 3] + r[:, 0] * ox + r[:, 1] * oy + r[:, 2] * oz
    return pose


def _wrap(angle: float) -> float:
    """The angle in [-pi, pi]."""
    return math.remainder(angle, 2.0 * math.pi)


def _nearest_turn(angle: float, seed: float, limit: float) -> float:
    """`angle` plus the whole turns that bring it nearest `seed` within [-limit, limit]."""
    best = None
    for turns in (-2, -1, 0, 1, 2):
        candidate = angle + turns * 2.0 * math.pi
        if abs(candidate) <= limit + 1e-12 and (best is None or abs(candidate - seed) < abs(best - seed)):
            best = candidate
    return angle if best is None else best


def _clamped_acos(value: float, what: str) -> float:
    if not -1.0 - IK_DOMAIN_SLACK <= value <= 1.0 + IK_DOMAIN_SLACK:
        raise ValueError(f"inverse kinematics: the pose is out of reach ({what})")
    return math.acos(min(1.0, max(-1.0, value)))


def ik_solutions(flange_target: ArrayLike, wrist_3_seed_rad: float = 0.0) -> list[tuple[float, ...]]:
    """Every joint solution (up to 8: shoulder left/right x wrist up/down x elbow up/down) that puts the flange at
    `flange_target` (4x4, base frame), each angle in [-pi, pi]; in closed form on the DH chain (Hawkins' analytic
    solution for the UR arms). At the wrist singularity (joint 5 at 0 or pi) joints 4 and 6 turn the same axis, and
    joint 6 takes `wrist_3_seed_rad`. An empty list: out of reach."""
    t = _as_tuple(flange_target)
    a2, a3, d4, d6 = (float(v) for v in (DH_A[1], DH_A[2], DH_D[3], DH_D[5]))
    # The wrist centre (joint 5's origin) lies d6 back along the flange axis; joint 1 must put it at d4 off its plane.
    wx, wy = t[0][3] - d6 * t[0][2], t[1][3] - d6 * t[1][2]
    radius = math.hypot(wx, wy)
    if radius == 0.0:
        return []
    try:
        phi = _clamped_acos(d4 / radius, "the wrist centre inside the shoulder's cylinder")
    except ValueError:
        return []
    psi = math.atan2(wy, wx)
    solutions = []
    for q1 in (psi + phi + math.pi / 2, psi - phi + math.pi / 2):
        c1, s1 = math.cos(q1), math.sin(q1)
        # Joint 2's axis z1 = (s1, -c1, 0): the flange axis makes the angle q5 with it.
        c5 = s1 * t[0][2] - c1 * t[1][2]
        try:
            q5_abs = _clamped_acos(c5, "the wrist")
        except ValueError:
            continue
        for q5 in (q5_abs, -q5_abs):
            s5 = math.sin(q5)
            if abs(s5) < WRIST_SINGULAR_SIN:
                q6 = wrist_3_seed_rad
            else:
                # z1 . x6 = s5 cos q6 and z1 . y6 = -s5 sin q6.
                zx6, zy6 = s1 * t[0][0] - c1 * t[1][0], s1 * t[0][1] - c1 * t[1][1]
                q6 = math.atan2(-zy6 / s5, zx6 / s5)
            # Frames 1 to 4 lie in joint 2's plane: the shoulder, elbow and wrist 1 form a planar 2-link chain.
            t14 = _compose(_compose(_invert(_link(0, q1)), t), _invert(_compose(_link(4, q5), _link(5, q6))))
            x, y = t14[0][3], t14[1][3]
            try:
                q3_abs = _clamped_acos((x * x + y * y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3), "the elbow")
            except ValueError:
                continue
            q234 = math.atan2(t14[1][0], t14[0][0])
            for q3 in (q3_abs, -q3_abs):
                q2 = math.atan2(y, x) - math.atan2(a3 * math.sin(q3), a2 + a3 * math.cos(q3))
                solutions.append(tuple(_wrap(v) for v in (q1, q2, q3, q234 - q2 - q3, q5, q6)))
    return solutions


def solve_ik(target: ArrayLike, q_seed: ArrayLike, tool_offset_m: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Joint angles that put the tool frame (flange + `tool_offset_m` along the flange axes) at `target` (4x4, base
    frame): of the closed-form solutions, each joint turned by whole turns nearest `q_seed` within its range, the
    one nearest `q_seed`. Exact to rounding (< 1e-9 m against `dh_forward_kinematics`), and the same bits on every
    CPU: plain floats and libm, no BLAS. Raises ValueError when the pose is out of reach."""
    t = np.array(_as_tuple(target))
    seed = [float(v) for v in np.asarray(q_seed, float).reshape(6)]
    ox, oy, oz = (float(v) for v in np.asarray(tool_offset_m, float).reshape(3))
    r = t[:3, :3]
    flange = t.copy()
    flange[:3, 3] = t[:3, 3] - (r[:, 0] * ox + r[:, 1] * oy + r[:, 2] * oz)
    best, best_distance = None, math.inf
    for solution in ik_solutions(flange, wrist_3_seed_rad=_wrap(seed[5])):
        q = [_nearest_turn(v, s, float(limit)) for v, s, limit in zip(solution, seed, JOINT_LIMIT_RAD, strict=True)]
        distance = math.fsum((v - s) ** 2 for v, s in zip(q, seed, strict=True))
        if distance < best_distance:
            best, best_distance = q, distance
    if best is None:
        raise ValueError("inverse kinematics: the pose is out of reach")
    reached = tool_pose(best, (ox, oy, oz))
    if not (
        np.all(np.isfinite(reached))
        and np.abs(reached[:3, 3] - t[:3, 3]).max() < IK_CHECK_M
        and np.abs(reached[:3, :3] - r).max() < IK_CHECK_M
    ):
        raise ValueError("inverse kinematics: the pose is out of reach")
    return np.array(best)
