"""Joint trajectories for the UR emulator: what the controller's movej / movel / stopj produce, sampled at the
control period. Poses are UR pose vectors [x, y, z, rx, ry, rz] (metres, rotation vector) of the TCP in the base
frame; the TCP offset is the controller's (set_tcp)."""

from __future__ import annotations

import numpy as np

from v2f.robot.planner import linear_trajectory as planned_linear_trajectory
from v2f.robot.so3 import matrix_to_pose, pose_to_matrix
from v2f.robot.ur10e import dh_forward_kinematics, solve_ik


def tcp_pose(q: np.ndarray, tcp_offset: np.ndarray) -> np.ndarray:
    """The TCP pose vector at joint angles q, with a TCP offset given as a pose vector in the flange frame."""
    return matrix_to_pose(dh_forward_kinematics(q) @ pose_to_matrix(tcp_offset))


def linear_trajectory(
    q0: np.ndarray, target: np.ndarray, tcp_offset: np.ndarray, speed: float, accel: float, dt: float
) -> np.ndarray:
    """movel to the TCP pose vector `target` with the controller's TCP offset; ValueError when a waypoint has no IK."""
    tool = pose_to_matrix(tcp_offset)
    flange_of_tcp = np.linalg.inv(tool)
    start = dh_forward_kinematics(q0) @ tool
    return planned_linear_trajectory(
        q0,
        start,
        pose_to_matrix(target),
        speed,
        accel,
        dt,
        lambda waypoint, seed: solve_ik(waypoint @ flange_of_tcp, seed),
    )


def stop_trajectory(q: np.ndarray, qd: np.ndarray, decel: float, dt: float) -> np.ndarray:
    """stopj / stopl: the joints slow down together, the fastest at `decel` (rad/s^2), to rest."""
    t_stop = max(float(np.abs(qd).max()) / max(decel, 1e-9), dt)
    t = np.arange(dt, t_stop + dt, dt).clip(max=t_stop)[:, None]
    return q + qd * (t - t**2 / (2 * t_stop))
