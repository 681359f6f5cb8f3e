"""Joint trajectories for the UR emulator: what the controller's movej / movel / stopj produce, sampled at the
control period. Poses are UR pose vectors [x, y, z, rx, ry, rz] (metres, rotation vector) of the TCP in the base
frame; the TCP offset is the controller's (set_tcp)."""

from __future__ import annotations

import numpy as np

from v2f.robot.planner import ik_knots, linear_waypoint, trapezoid
from v2f.robot.so3 import matrix_to_pose, pose_to_matrix, so3_log
from v2f.robot.ur10e import dh_forward_kinematics, solve_ik


def tcp_pose(q: np.ndarray, tcp_offset: np.ndarray) -> np.ndarray:
    """The TCP pose vector at joint angles q, with a TCP offset given as a pose vector in the flange frame."""
    return matrix_to_pose(dh_forward_kinematics(q) @ pose_to_matrix(tcp_offset))


def linear_trajectory(
    q0: np.ndarray, target: np.ndarray, tcp_offset: np.ndarray, speed: float, accel: float, dt: float
) -> np.ndarray:
    """movel: a straight TCP line with the orientation on the geodesic; ValueError when a waypoint has no IK."""
    tool = pose_to_matrix(tcp_offset)
    start = dh_forward_kinematics(q0) @ tool
    goal = pose_to_matrix(target)
    rot_delta = so3_log(goal[:3, :3] @ start[:3, :3].T)
    distance = float(np.linalg.norm(goal[:3, 3] - start[:3, 3]))
    fractions = trapezoid(max(distance, 1e-9), speed, accel, dt)
    flange_of_tcp = np.linalg.inv(tool)
    qs = np.empty((len(fractions), 6))
    q_prev, previous = np.asarray(q0, float), -1
    for knot in ik_knots(len(fractions)):
        waypoint = linear_waypoint(start, goal, rot_delta, fractions[knot])
        q = solve_ik(waypoint @ flange_of_tcp, q_prev, max_iterations=50)
        steps = np.arange(previous + 1, knot + 1)
        qs[steps] = q_prev + (q - q_prev) * ((steps - previous) / (knot - previous))[:, None]
        q_prev, previous = q, knot
    return qs


def stop_trajectory(q: np.ndarray, qd: np.ndarray, decel: float, dt: float) -> np.ndarray:
    """stopj / stopl: the joints slow down together, the fastest at `decel` (rad/s^2), to rest."""
    t_stop = max(float(np.abs(qd).max()) / max(decel, 1e-9), dt)
    t = np.arange(dt, t_stop + dt, dt).clip(max=t_stop)[:, None]
    return q + qd * (t - t**2 / (2 * t_stop))
