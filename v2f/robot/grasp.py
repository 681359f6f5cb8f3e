"""The side grasp of a date lying on a stand: where the TCP goes."""

from __future__ import annotations

import math

import numpy as np


def side_grasp_pose(centre_m: np.ndarray, length_axis: np.ndarray) -> np.ndarray:
    """TCP pose (4x4) at a fruit's centre for a side grasp: approach along its level length axis, pointing away from
    the robot base (+x), pads across its width."""
    approach = np.array([length_axis[0], length_axis[1], 0.0], float)
    approach /= math.hypot(approach[0], approach[1])  # no BLAS dot: the same bits on every CPU
    if approach[0] < 0:
        approach = -approach
    pinch = np.cross([0.0, 0.0, 1.0], approach)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([np.cross(pinch, approach), pinch, approach], axis=1)
    pose[:3, 3] = centre_m
    return pose


APPROACH_OFFSET_M = 0.08  # the pre-grasp pose lies this far back along the approach axis
APPROACH_CLEARANCE_M = 0.05  # and is entered from this far above


def approach_poses(grasp: np.ndarray, offset_m: float = APPROACH_OFFSET_M) -> tuple[np.ndarray, np.ndarray]:
    """(above, pre-grasp): the TCP poses on the way in to `grasp` (4x4), the last leg a straight line along the
    approach axis so that the open pads slide past the fruit."""
    pre = grasp.copy()
    pre[:3, 3] = grasp[:3, 3] - offset_m * grasp[:3, 2]
    above = pre.copy()
    above[2, 3] += APPROACH_CLEARANCE_M
    return above, pre
