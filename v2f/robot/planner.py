"""Jerk-limited motions from ruckig, the online trajectory generator that MoveIt 2 and Franka's stack use, sampled
at the control period: the shape of every joint and linear move (the twin's arm, the cell and the UR emulator
alike).

A joint move runs rest to rest on one straight line in joint space. A linear move is a straight TCP line whose path
parameter follows a 1-D profile, through segments of falling speed without stopping between them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

from v2f.robot.so3 import rotation_product, so3_exp, so3_log

IK_EVERY = 10  # control ticks between IK solutions of a linear move (a 20 ms planning grid at 500 Hz)
# Each acceleration builds up over this long (jerk limit = acceleration / JERK_RAMP_S). The UR10e publishes no jerk
# limit; 50 ms keeps the servos' tracking error (which pushes soft fruits off the stand) small at a 25 ms cost per
# acceleration phase against a trapezoid's step.
JERK_RAMP_S = 0.05
MAX_MOTION_S = 60.0  # a plan slower than this is a limit set near zero, not a motion
SPEED_ITERATIONS = 6  # rescalings of a move's speed until its TCP (joint moves) or joints (lines) keep the limit
TCP_SPEED_EVERY = 5  # ticks between the TCP positions that measure a joint move's TCP speed (10 ms at 500 Hz)


def _calculate(
    start: Sequence[float],
    goal: Sequence[float],
    speed: float,
    accel: float,
    start_velocity: Sequence[float] | None = None,
    start_acceleration: Sequence[float] | None = None,
    goal_velocity: Sequence[float] | None = None,
) -> Trajectory:
    dof = len(start)
    otg, inp, trajectory = Ruckig(dof), InputParameter(dof), Trajectory(dof)
    inp.current_position = [float(v) for v in start]
    inp.target_position = [float(v) for v in goal]
    if start_velocity is not None:
        inp.current_velocity = [float(v) for v in start_velocity]
    if start_acceleration is not None:
        inp.current_acceleration = [float(v) for v in start_acceleration]
    if goal_velocity is not None:
        inp.target_velocity = [float(v) for v in goal_velocity]
    inp.max_velocity = [speed] * dof
    inp.max_acceleration = [accel] * dof
    inp.max_jerk = [accel / JERK_RAMP_S] * dof
    # From rest to rest all joints move on one straight line in joint space (a movej); the 1-D profiles of a line
    # start or end moving, where there is nothing to synchronise.
    inp.synchronization = Synchronization.Phase
    result = otg.calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise ValueError(f"no motion within the limits ({result.name})")
    if trajectory.duration > MAX_MOTION_S:
        raise ValueError(f"no motion within the limits: it would take {trajectory.duration:.3g} s")
    return trajectory


def _ticks(duration_s: float, dt_s: float) -> np.ndarray:
    """The sample times of a motion: every tick after its start, the last one clipped to its end."""
    return np.arange(1, max(math.ceil(duration_s / dt_s - 1e-9), 1) + 1) * dt_s


def _sample(trajectory: Trajectory, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    states = [trajectory.at_time(min(float(t), trajectory.duration)) for t in times]
    return tuple(np.array([s[i] for s in states], float) for i in range(3))


def path_fractions(distance: float, segments: Sequence[tuple[float, float]], accel: float, dt_s: float) -> np.ndarray:
    """Fractions of `distance` covered at each control tick by a jerk-limited profile through `segments`:
    (fraction of the distance where the segment ends, its speed), the speeds falling; the path never stops between
    segments and ends at rest (units of `distance` per s and per s^2)."""
    if distance <= 1e-12:
        return np.array([1.0])
    position, velocity, acceleration, parts = 0.0, 0.0, 0.0, []
    for k, (until, speed) in enumerate(segments):
        last = k == len(segments) - 1
        leave = 0.0 if last else min(segments[k + 1][1], speed)
        trajectory = _calculate([position], [until * distance], speed, accel, [velocity], [acceleration], [leave])
        times = _ticks(trajectory.duration, dt_s) if last else np.arange(1, int(trajectory.duration / dt_s) + 1) * dt_s
        if len(times):
            p, v, a = _sample(trajectory, times)
            parts.append(p[:, 0])
            position, velocity, acceleration = float(p[-1, 0]), float(v[-1, 0]), float(a[-1, 0])
    return np.clip(np.concatenate(parts) / distance, 0.0, 1.0)


def joint_trajectory(
    q0: np.ndarray,
    q1: np.ndarray,
    speed: float,
    accel: float,
    dt_s: float,
    tcp_position: Callable[[np.ndarray], Sequence[float]] | None = None,
    tcp_speed_m_s: float | None = None,
) -> np.ndarray:
    """Joint targets (n, 6) of a joint move (movej) from rest at `q0` to rest at `q1`, every joint within `speed`
    (rad/s) and `accel` (rad/s^2), all on one straight line in joint space. With `tcp_position` (joints -> TCP xyz,
    m) and `tcp_speed_m_s`, the joint speed is scaled down until the TCP's peak speed stays under that limit."""
    q0, q1, scale = np.asarray(q0, float), np.asarray(q1, float), 1.0
    for _ in range(SPEED_ITERATIONS):
        trajectory = _calculate(q0, q1, speed * scale, accel)
        qs = _sample(trajectory, _ticks(trajectory.duration, dt_s))[0]
        if tcp_position is None or tcp_speed_m_s is None or len(qs) < 2:
            return qs
        peak = _peak_tcp_speed(np.vstack([q0, qs])[::TCP_SPEED_EVERY], tcp_position, TCP_SPEED_EVERY * dt_s)
        if peak <= tcp_speed_m_s:
            return qs
        scale *= 0.98 * tcp_speed_m_s / peak
    raise ValueError(f"no joint move keeps the TCP under {tcp_speed_m_s} m/s")


def _peak_tcp_speed(qs: np.ndarray, tcp_position: Callable[[np.ndarray], Sequence[float]], dt_s: float) -> float:
    points = [tuple(float(v) for v in tcp_position(q)) for q in qs]
    return max(math.dist(a, b) for a, b in itertools.pairwise(points)) / dt_s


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
    slow_from: tuple[float, float] | None = None,
    joint_speed_rad_s: float | None = None,
) -> np.ndarray:
    """Joint targets (n, 6) of a linear move (movel) from the TCP pose `start` (at joints `q0`) to `goal`: a straight
    line on a jerk-limited profile, the orientation on the geodesic, IK solved by `ik(tcp_pose, q_seed)` at every
    knot and the joints interpolated between knots. `slow_from` (metres before the goal, speed) slows the last part
    of the line without stopping; with `joint_speed_rad_s` the line slows until no joint moves faster. `ik` raises
    ValueError where a waypoint has no solution."""
    rot_delta = so3_log(rotation_product(goal[:3, :3], start[:3, :3].T))
    distance = max(math.hypot(*(float(v) for v in goal[:3, 3] - start[:3, 3])), 1e-9)
    scale, rate = 1.0, None
    for _ in range(SPEED_ITERATIONS):
        segments = [(1.0, speed_m_s * scale)]
        if slow_from is not None and 0 < slow_from[0] < distance and slow_from[1] < speed_m_s * scale:
            segments = [(1.0 - slow_from[0] / distance, speed_m_s * scale), (1.0, slow_from[1])]
        fractions = path_fractions(distance, segments, accel_m_s2, dt_s)
        if rate is not None:
            # The fastest joint's speed at each tick from the last pass's rates along the path (rad per unit
            # fraction, between its knots) x the path's speed: a line still too fast slows again without IK.
            knots_at, per_fraction = rate
            along = np.diff(np.concatenate([[0.0], fractions]))
            where = np.clip(np.searchsorted(knots_at, fractions), 0, len(per_fraction) - 1)
            peak = float((per_fraction[where] * along).max()) / dt_s
            if peak > joint_speed_rad_s:
                scale *= 0.99 * joint_speed_rad_s / peak
                continue
        qs, knots = np.empty((len(fractions), 6)), ik_knots(len(fractions))
        q_prev, previous = np.asarray(q0, float), -1
        for knot in knots:
            q = ik(linear_waypoint(start, goal, rot_delta, fractions[knot]), q_prev)
            steps = np.arange(previous + 1, knot + 1)
            qs[steps] = q_prev + (q - q_prev) * (steps - previous)[:, None] / (knot - previous)
            q_prev, previous = q, knot
        if joint_speed_rad_s is None:
            return qs
        peak = float(np.abs(np.diff(np.vstack([q0, qs]), axis=0)).max()) / dt_s
        if peak <= joint_speed_rad_s:
            return qs
        scale *= 0.99 * joint_speed_rad_s / peak
        at = np.concatenate([[0.0], fractions[knots]])
        moved = np.abs(np.diff(np.vstack([q0, qs[knots]]), axis=0)).max(axis=1)
        rate = (at[1:], moved / np.maximum(np.diff(at), 1e-12))
    raise ValueError(f"no line keeps every joint under {joint_speed_rad_s} rad/s")
