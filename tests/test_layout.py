"""The cell's layout as a checked design input (`v2f.sim.layout`): reach from home, the place offset against the
stands, and the camera's view from home, rendered."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import v2f.sim  # noqa: F401  (GL backend first)
from v2f.control.episode import EpisodeConfig, run_episode
from v2f.errors import InputError
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.ur10e import FAR_HOME_Q, HOME_Q, solve_ik, tool_pose
from v2f.sim.config import SceneConfig
from v2f.sim.layout import layout_problem, place_offset_problem, reach_problem, robot_pixels_in_view
from v2f.sim.scene import Twin

PLACE = (0.0, 0.10, 0.0)


def _home_at(xyz) -> np.ndarray:
    pose = tool_pose(HOME_Q, TOOL_OFFSET_M)
    pose[:3, 3] = xyz
    return solve_ik(pose, HOME_Q, tool_offset_m=TOOL_OFFSET_M)


def test_the_default_layout_and_the_far_home_pass():
    for home in (HOME_Q, FAR_HOME_Q):
        assert layout_problem(SceneConfig(), tuple(home), PLACE, 0.08) is None


def test_a_place_offset_that_misses_the_place_stand_is_refused():
    assert place_offset_problem(SceneConfig(), PLACE) is None
    problem = place_offset_problem(SceneConfig(), (0.0, 0.12, 0.0))
    assert "does not reach the place stand" in problem
    moved = replace(SceneConfig(), place_stand_m=(0.8, 0.07))
    assert place_offset_problem(moved, (0.0, 0.12, 0.0)) is None


def test_stands_out_of_reach_are_refused():
    assert reach_problem(SceneConfig(), HOME_Q, PLACE, 0.08) is None
    far = replace(
        SceneConfig(),
        pick_stand_m=(1.45, -0.05),
        place_stand_m=(1.45, 0.05),
        camera_position_m=(1.45, -0.05, 1.045),
        camera_target_m=(1.45, -0.05, 0.82),
    )
    assert "out of the arm's reach" in reach_problem(far, HOME_Q, PLACE, 0.08)


def test_the_view_check_sees_an_arm_over_the_stands():
    twin = Twin(SceneConfig(), None)
    assert robot_pixels_in_view(twin, HOME_Q) == {"zed_left": 0, "zed_right": 0}
    over = _home_at((0.8, -0.05, 0.15))  # the gripper right under the camera
    seen = robot_pixels_in_view(twin, over)
    assert min(seen.values()) > 1000
    np.testing.assert_array_equal(twin.data.qpos[twin.ids.arm_qpos], HOME_Q)  # the twin is left as it was
    problem = layout_problem(SceneConfig(), tuple(over), PLACE, 0.08)
    assert "in the camera's view" in problem


def test_an_episode_refuses_a_bad_layout_and_starts_at_its_home(small_model):
    bad = EpisodeConfig(cultivar="Ajwa", seed=3)
    bad = replace(bad, controller=replace(bad.controller, place_offset_m=(0.0, 0.2, 0.0)))
    with pytest.raises(InputError, match=r"^layout: controller\.place_offset_m"):
        run_episode(bad, *small_model, rescan_deformed=False)
    far = EpisodeConfig(cultivar="Ajwa", seed=3)
    far = replace(far, controller=replace(far.controller, home_q=tuple(FAR_HOME_Q.tolist())))
    near = run_episode(EpisodeConfig(cultivar="Ajwa", seed=3), *small_model, rescan_deformed=False)
    result = run_episode(far, *small_model, rescan_deformed=False)
    assert result.log.outcome == near.log.outcome == "placed"
    # The far home is farther from the stands: the approach and the way home take longer, the rest does not.
    assert result.log.phase_durations_s["approach"] > near.log.phase_durations_s["approach"]
    assert result.log.phase_durations_s["home"] > near.log.phase_durations_s["home"]
    np.testing.assert_allclose(result.world.twin.data.qpos[result.world.twin.ids.arm_qpos], FAR_HOME_Q, atol=5e-3)
