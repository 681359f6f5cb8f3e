"""The side grasp of a date lying on a stand: where the TCP goes."""

from __future__ import annotations

import numpy as np


def side_grasp_pose(centre_m: np.ndarray, length_axis: np.ndarray) -> np.ndarray:
    """TCP pose (4x4) at a fruit's centre for a side grasp: approach along its level length axis, pointing away from
    the robot base (+x), pads across its width."""
    approach = np.array([length_axis[0], length_axis[1], 0.0], float)
    approach /= np.linalg.norm(approach)
    if approach[0] < 0:
        approach = -approach
    pinch = np.cross([0.0, 0.0, 1.0], approach)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([np.cross(pinch, approach), pinch, approach], axis=1)
    pose[:3, 3] = centre_m
    return pose
