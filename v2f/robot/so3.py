"""Rotations: the SO(3) log and exp maps (axis-angle vectors, rad) and UR pose vectors [x, y, z, rx, ry, rz]."""

from __future__ import annotations

import numpy as np


def so3_log(rot: np.ndarray) -> np.ndarray:
    """Axis-angle vector (rad) of the 3x3 rotation `rot`; near a half turn the (unscaled) axis, whose direction is
    all a solver needs there."""
    angle = np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0))
    if angle < 1e-9:
        return np.zeros(3)
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    return axis * angle / (2.0 * np.sin(angle)) if angle < np.pi - 1e-6 else axis


def so3_exp(vector: np.ndarray) -> np.ndarray:
    """3x3 rotation of the axis-angle vector `vector` (rad), by Rodrigues' formula."""
    angle = float(np.linalg.norm(vector))
    if angle < 1e-12:
        return np.eye(3)
    k = vector / angle
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross


def pose_to_matrix(pose: np.ndarray) -> np.ndarray:
    """4x4 transform of a UR pose vector [x, y, z, rx, ry, rz] (m, rotation vector in rad)."""
    matrix = np.eye(4)
    matrix[:3, :3] = so3_exp(np.asarray(pose[3:6], float))
    matrix[:3, 3] = pose[:3]
    return matrix


def matrix_to_pose(matrix: np.ndarray) -> np.ndarray:
    """UR pose vector [x, y, z, rx, ry, rz] of a 4x4 transform."""
    return np.concatenate([matrix[:3, 3], so3_log(matrix[:3, :3])])
