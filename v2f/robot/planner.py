"""Trapezoidal speed profiles, sampled at the control period: the shape of every joint and linear move (the
twin's arm and the UR emulator alike)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from v2f.robot.so3 import rotation_product, so3_exp, so3_log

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
    waypoint[:3, :3] = rotation_product(so3_exp(fraction * rot_delta), start[:3, :3])
    waypoint[:3, 3] = start[:3, 3] + fraction * (goal[:3, 3] - start[:3, 3])
    return waypoint


def linear_trajectory(
    q0: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    speed_m_s: float,
    accel_m_s2: float,
    dt_s: float,
    ik: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> np.ndarray:
    """Joint targets (n, 6) of a linear move (movel) from the TCP pose `start` (at joints `q0`) to `goal`: a straight
    line on a trapezoid, the orientation on the geodesic, IK solved by `ik(tcp_pose, q_seed)` at every knot and the
    joints interpolated between knots. `ik` raises ValueError where a waypoint has no solution."""
    rot_delta = so3_log(rotation_product(goal[:3, :3], start[:3, :3].T))
    distance = math.hypot(*(float(v) for v in goal[:3, 3] - start[:3, 3]))
    fractions = trapezoid(max(distance, 1e-9), speed_m_s, accel_m_s2, dt_s)
    qs = np.empty((len(fractions), 6))
    q_prev, previous = np.asarray(q0, float), -1
    for knot in ik_knots(len(fractions)):
        q = ik(linear_waypoint(start, goal, rot_delta, fractions[knot]), q_prev)
        steps = np.arange(previous + 1, knot + 1)
        qs[steps] = q_prev + (q - q_prev) * (steps - previous)[:, None] / (knot - previous)
        q_prev, previous = q, knot
    return qs
