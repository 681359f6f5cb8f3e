"""The load cell's scale check at connect: the cell weighs its own pad. The turn that points the cell up is checked
against rotation algebra, and the weighing against MuJoCo's force sensor in the twin (the truth), with the scale
right and wrong."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from v2f.control.weighing import SCALE_TOLERANCE, ScaleCheckFailed, weigh_pad
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.interfaces import ForceReading
from v2f.robot.pads import LOAD_CELL_AXIS_TOOL, PAD_MASS_KG, STANDARD_GRAVITY_M_S2, pad_weight_n, weighing_rotation
from v2f.robot.so3 import so3_exp, so3_log
from v2f.robot.ur10e import HOME_Q, tool_pose


def _random_rotation(rng) -> np.ndarray:
    return so3_exp(rng.normal(size=3))


def _height(rotation: np.ndarray) -> float:
    """How far up the cell's axis points (1: straight up)."""
    return float((rotation @ np.array(LOAD_CELL_AXIS_TOOL))[2])


def test_the_weighing_turn_points_the_cell_highest_by_a_turn_about_a_free_tool_axis():
    rng = np.random.default_rng(3)
    angles = np.linspace(-np.pi, np.pi, 3601)
    refused = 0
    for _ in range(200):
        rotation = _random_rotation(rng)
        # The truth by search: every turn about the tool's x and z axes (both normal to the cell's axis).
        best = max(_height(rotation @ so3_exp(axis * a)) for axis in np.eye(3)[[0, 2]] for a in angles)
        if best < 0.99:
            with pytest.raises(ValueError, match="points the load cell up"):
                weighing_rotation(rotation)
            refused += 1
            continue
        turned = weighing_rotation(rotation)
        assert np.allclose(turned.T @ turned, np.eye(3), atol=1e-12)
        assert _height(turned) == pytest.approx(best, abs=1e-6)
        assert pad_weight_n(turned) == pytest.approx(PAD_MASS_KG * STANDARD_GRAVITY_M_S2 * _height(turned), rel=1e-12)
        # The turn, in the tool frame, is about an axis normal to the cell's: the cell's axis alone swings.
        assert abs(float(so3_log(rotation.T @ turned) @ np.array(LOAD_CELL_AXIS_TOOL))) < 1e-9
    assert 0 < refused < 200


def test_on_the_home_pose_the_turn_is_the_last_wrist_joint_alone():
    home = tool_pose(HOME_Q, TOOL_OFFSET_M)
    assert pad_weight_n(home[:3, :3]) == pytest.approx(0.0, abs=1e-6)  # the cell's axis lies horizontal at home
    from v2f.robot.ur10e import solve_ik

    turned = home.copy()
    turned[:3, :3] = weighing_rotation(home[:3, :3])
    delta = solve_ik(turned, HOME_Q, tool_offset_m=TOOL_OFFSET_M) - HOME_Q
    assert np.allclose(delta[:5], 0.0, atol=1e-9) and abs(delta[5]) == pytest.approx(np.pi / 2, abs=1e-5)


@dataclass
class ScaledCell:
    """A load cell whose scale is off by `factor` (a wrong `[loadcell] scale`, or a reversed cell at -1)."""

    inner: object
    factor: float

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def observe(self) -> ForceReading:
        reading = self.inner.observe()
        return ForceReading(reading.force_n * self.factor, reading.timestamp_s)


@pytest.mark.parametrize("factor", [1.0, 0.0, 0.5, 1.0 - 2 * SCALE_TOLERANCE, 1.0 + 2 * SCALE_TOLERANCE, -1.0])
def test_the_twin_cell_weighs_its_pad_and_a_wrong_scale_is_found(factor):
    from v2f.sim.backend import SimWorld, sim_robot
    from v2f.sim.config import SceneConfig
    from v2f.sim.snapshot import make_twin

    world = SimWorld(make_twin(SceneConfig(), "Barhi", "Normal", 1), seed=1)
    robot = sim_robot(world)
    robot.load_cell = ScaledCell(robot.load_cell, factor)
    robot.connect()
    if factor == 1.0:
        weighing = weigh_pad(robot, HOME_Q, PAD_MASS_KG)
        assert weighing.ratio == pytest.approx(1.0, abs=0.05)
    else:
        with pytest.raises(ScaleCheckFailed, match=r"scale check failed: the load cell weighs its pad at -?\d"):
            weigh_pad(robot, HOME_Q, PAD_MASS_KG)
    # Back home either way: the episode (or the operator) starts from where the arm was.
    assert np.allclose(robot.arm.observe().q, HOME_Q, atol=2e-3)
