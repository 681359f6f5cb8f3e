"""Trapezoidal speed profiles, sampled at the control period: the shape of every joint and linear move (the
twin's arm and the UR emulator alike)."""

from __future__ import annotations

import numpy as np

from v2f.robot.so3 import so3_exp

IK_EVERY = 10  # control ticks between IK solutions of a linear move (a 20 ms planning grid at 500 Hz)


def trapezoid(distance: float, speed: float, accel: float, dt_s: float) -> np.ndarray:
    """Fractions of `distance` covered at each control tick (every `dt_s` seconds) by a trapezoidal speed profile
    with cruise `speed` and acceleration `accel` (units of `distance` per s and per s^2)."""
    if distance <= 1e-12:
        return np.array([1.0])
    t_acc = speed / accel
    if accel * t_acc**2 > distance:  # triangular: never reaches the cruise speed
        t_acc = np.sqrt(distance / accel)
        speed = accel * t_acc
    t_total = 2 * t_acc + (distance - accel * t_acc**2) / speed
    t = np.arange(dt_s, t_total + dt_s, dt_s)
    s = np.where(
        t < t_acc,
        0.5 * accel * t**2,
        np.where(
            t < t_total - t_acc,
            0.5 * accel * t_acc**2 + speed * (t - t_acc),
            distance - 0.5 * accel * np.clip(t_total - t, 0, None) ** 2,
        ),
    )
    return np.clip(s / distance, 0.0, 1.0)


def joint_trajectory(q0: np.ndarray, q1: np.ndarray, speed: float, accel: float, dt_s: float) -> np.ndarray:
    """Joint targets (n, 6) of a joint move (movej): all joints start and stop together, the largest move on a
    trapezoid at `speed` (rad/s) and `accel` (rad/s^2)."""
    delta = np.asarray(q1, float) - q0
    fractions = trapezoid(float(np.abs(delta).max()), speed, accel, dt_s)
    return q0 + fractions[:, None] * delta


def ik_knots(n_ticks: int, ik_every: int = IK_EVERY) -> np.ndarray:
    """Tick indices of a linear move at which IK is solved (every `ik_every`-th and the last); joints interpolate
    between them."""
    return np.unique(np.append(np.arange(0, n_ticks, ik_every), n_ticks - 1))


def linear_waypoint(start: np.ndarray, goal: np.ndarray, rot_delta: np.ndarray, fraction: float) -> np.ndarray:
    """4x4 pose `fraction` of the way from `start` to `goal` on a straight line, the orientation on the geodesic
    `rot_delta` (the SO(3) log of goal @ start^T)."""
    waypoint = np.eye(4)
    waypoint[:3, :3] = so3_exp(fraction * rot_delta) @ start[:3, :3]
    waypoint[:3, 3] = start[:3, 3] + fraction * (goal[:3, 3] - start[:3, 3])
    return waypoint
