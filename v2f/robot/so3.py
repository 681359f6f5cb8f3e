"""Rotations: the SO(3) log and exp maps (axis-angle vectors, rad) and UR pose vectors [x, y, z, rx, ry, rz].

Plain floats and libm throughout (no BLAS, no SIMD-dispatched ufuncs), so that a motion planned from them is the
same bits on every CPU."""

from __future__ import annotations

import math

import numpy as np


def rotation_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for 3x3 matrices, summed in a fixed order."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a[:, 0:1] * b[0:1, :] + a[:, 1:2] * b[1:2, :] + a[:, 2:3] * b[2:3, :]


def matvec3(rows: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """rows @ vector for an (n, 3) array (a rotation, or n vectors dotted with one), summed in a fixed order."""
    rows, vector = np.asarray(rows, float), np.asarray(vector, float)
    return rows[:, 0] * vector[0] + rows[:, 1] * vector[1] + rows[:, 2] * vector[2]


def dot3(a: np.ndarray, b: np.ndarray) -> float:
    """a . b for two 3-vectors, summed in a fixed order."""
    return float(a[0]) * float(b[0]) + float(a[1]) * float(b[1]) + float(a[2]) * float(b[2])


def so3_log(rot: np.ndarray) -> np.ndarray:
    """Axis-angle vector (rad) of the 3x3 rotation `rot`; near a half turn the (unscaled) axis, whose direction is
    all a solver needs there."""
    r = np.asarray(rot, float)
    trace = float(r[0, 0]) + float(r[1, 1]) + float(r[2, 2])
    angle = math.acos(min(1.0, max(-1.0, (trace - 1.0) / 2.0)))
    if angle < 1e-9:
        return np.zeros(3)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return axis * (angle / (2.0 * math.sin(angle))) if angle < math.pi - 1e-6 else axis


def so3_exp(vector: np.ndarray) -> np.ndarray:
    """3x3 rotation of the axis-angle vector `vector` (rad), by Rodrigues' formula."""
    x, y, z = (float(v) for v in np.asarray(vector, float).reshape(3))
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return np.eye(3)
    kx, ky, kz = x / angle, y / angle, z / angle
    cross = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
    return np.eye(3) + math.sin(angle) * cross + (1.0 - math.cos(angle)) * rotation_product(cross, cross)


def pose_to_matrix(pose: np.ndarray) -> np.ndarray:
    """4x4 transform of a UR pose vector [x, y, z, rx, ry, rz] (m, rotation vector in rad)."""
    matrix = np.eye(4)
    matrix[:3, :3] = so3_exp(np.asarray(pose[3:6], float))
    matrix[:3, 3] = pose[:3]
    return matrix


def matrix_to_pose(matrix: np.ndarray) -> np.ndarray:
    """UR pose vector [x, y, z, rx, ry, rz] of a 4x4 transform."""
    return np.concatenate([matrix[:3, 3], so3_log(matrix[:3, :3])])
