"""The cell's layout as a design input, checked before a twin episode runs: the arm reaches every grasp at both
stands from its home pose, the place offset the controller moves by puts the fruit on the place stand, and at home
no part of the arm or gripper is in either camera's view (the perception and the re-scan happen there).

Poses are in the workcell (robot base) frame; the stands and the camera are the scene's (`SceneConfig`, world).
"""

from __future__ import annotations

import functools
import math

import mujoco
import numpy as np

from v2f.robot.grasp import approach_poses, side_grasp_pose
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.ur10e import solve_ik
from v2f.sim.config import SceneConfig
from v2f.sim.scene import CAMERAS, Twin

# The grasp's directions the reach check covers: a date's length axis, which vision measures, at every 15 degrees
# (the side grasp approaches pointing away from the base, so half a turn covers them all).
REACH_YAWS_DEG = tuple(range(-90, 91, 15))
PLACE_OFFSET_TOLERANCE_M = 1e-3
TYPICAL_HALF_WIDTH_M = 0.013  # a date's centre above its stand's top (half a 2.6 cm width)
# What the view from home depends on: the rest of a scene (its physics, its randomisation) is left at the defaults,
# so that a campaign renders each layout once, not each rollout. The camera's jitter is a few millimetres against a
# home that keeps centimetres from the view's edge.
VIEW_FIELDS = (
    "table_height_m",
    "robot_base_m",
    "pick_stand_m",
    "place_stand_m",
    "stand_height_m",
    "stand_width_m",
    "stand_length_m",
    "camera_width",
    "camera_height",
    "camera_fx",
    "camera_fy",
    "camera_cx",
    "camera_cy",
    "camera_baseline_m",
    "camera_position_m",
    "camera_target_m",
    "camera_up_m",
)


def place_offset_problem(scene: SceneConfig, place_offset_m: tuple[float, float, float]) -> str | None:
    """Why the controller's place offset does not carry a fruit from the pick stand to the place stand, or None."""
    stands = np.subtract(scene.place_stand_m, scene.pick_stand_m)
    offset = np.asarray(place_offset_m, float)
    if math.dist((*stands, 0.0), offset) > PLACE_OFFSET_TOLERANCE_M:
        return (
            f"controller.place_offset_m {list(place_offset_m)} does not reach the place stand: the stands lie "
            f"{[round(float(v), 4) for v in stands]} m apart in x and y, at the same height"
        )
    return None


def reach_problem(
    scene: SceneConfig, home_q: np.ndarray, place_offset_m: tuple[float, float, float], approach_offset_m: float
) -> str | None:
    """Why some grasp at the stands is out of the arm's reach from `home_q` (or None): the grasp, its pre-grasp and
    the pose above it, at the pick stand and moved by the place offset, for every yaw of REACH_YAWS_DEG."""
    base = np.asarray(scene.robot_base_m, float)
    top = scene.table_height_m + scene.stand_height_m + TYPICAL_HALF_WIDTH_M
    centre = np.array([*scene.pick_stand_m, top]) - base
    for yaw in REACH_YAWS_DEG:
        axis = np.array([math.cos(math.radians(yaw)), math.sin(math.radians(yaw)), 0.0])
        for where, at in (("pick", centre), ("place", centre + np.asarray(place_offset_m, float))):
            grasp = side_grasp_pose(at, axis)
            above, pre = approach_poses(grasp, approach_offset_m)
            for what, target in (("above", above), ("pre-grasp", pre), ("grasp", grasp)):
                try:
                    solve_ik(target, np.asarray(home_q, float), tool_offset_m=TOOL_OFFSET_M)
                except ValueError:
                    return f"the {where} stand's {what} pose at yaw {yaw} degrees is out of the arm's reach"
    return None


def robot_pixels_in_view(twin: Twin, q: np.ndarray) -> dict[str, int]:
    """Pixels of the arm and gripper that each camera sees with the arm at joints `q` (the twin is left as it was)."""
    model, data = twin.model, twin.data
    arm_root = int(model.jnt_bodyid[twin.ids.arm_joints[0]])
    robot = np.zeros(model.ngeom, bool)
    for geom in range(model.ngeom):
        body = int(model.geom_bodyid[geom])
        while body not in (0, arm_root):
            body = int(model.body_parentid[body])
        robot[geom] = body == arm_root
    saved = data.qpos.copy()
    data.qpos[twin.ids.arm_qpos] = np.asarray(q, float)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, twin.config.camera_height, twin.config.camera_width)
    try:
        renderer.enable_segmentation_rendering()
        counts = {}
        for camera in CAMERAS:
            renderer.update_scene(data, camera=camera)
            seg = renderer.render()
            is_geom = seg[:, :, 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
            counts[camera] = int(np.count_nonzero(is_geom & robot[np.clip(seg[:, :, 0], 0, model.ngeom - 1)]))
    finally:
        renderer.close()
        data.qpos[:] = saved
        mujoco.mj_forward(model, data)
    return counts


@functools.lru_cache(maxsize=16)
def _view_problem(scene: SceneConfig, home_q: tuple[float, ...]) -> str | None:
    twin = Twin(scene, None)
    seen = {camera: n for camera, n in robot_pixels_in_view(twin, np.array(home_q)).items() if n}
    if seen:
        return f"at controller.home_q the arm is in the camera's view ({seen} pixels): perception would see it"
    return None


def layout_problem(
    scene: SceneConfig, home_q: tuple[float, ...], place_offset_m: tuple[float, float, float], approach_offset_m: float
) -> str | None:
    """Why this layout cannot run an episode, or None: the place offset, the reach, the view from home. The view is
    rendered once per scene and home (a campaign's worker checks each layout once)."""
    return (
        place_offset_problem(scene, place_offset_m)
        or reach_problem(scene, np.asarray(home_q, float), place_offset_m, approach_offset_m)
        or _view_problem(
            SceneConfig(**{name: getattr(scene, name) for name in VIEW_FIELDS}), tuple(float(v) for v in home_q)
        )
    )
