"""The scripted reference policy of the damage-aware grasp environment (`v2f.sim.suite`): from the observation
alone, IK to a side grasp along the controller's approach (`v2f.robot.grasp`), close one POS count at a time until
the load cell reads the hold force, lift, hold. `v2f sim rollout` runs it at the force a grasp policy decides."""

from __future__ import annotations

import numpy as np

from v2f.robot.grasp import approach_poses, side_grasp_pose
from v2f.robot.gripper_2f85 import POS_OPEN, TOOL_OFFSET_M, pos_of_width
from v2f.robot.ur10e import solve_ik, tool_pose
from v2f.sim.suite import ARM_JOINTS, GraspTaskConfig, gripper_action


class ScriptedGrasp:
    """Reference policy from the observation alone: IK waypoints to a side grasp (the controller's approach along
    the fruit's length), close one POS count at a time until the load cell reads `hold_force_n`, lift by `lift_m`,
    then hold."""

    def __init__(
        self,
        config: GraspTaskConfig,
        hold_force_n: float,
        lift_m: float = 0.04,
        gain_per_s: float = 8.0,
        steps_per_count: int = 2,
    ) -> None:
        self.config, self.hold_force_n, self.lift_m = config, hold_force_n, lift_m
        self.gain, self.steps_per_count = gain_per_s, steps_per_count
        self.phase = "plan"
        self.pos = POS_OPEN
        self._ticks = 0

    def _plan(self, obs) -> None:
        q = obs["arm_qpos"]
        tcp = tool_pose(q, TOOL_OFFSET_M)
        tcp_rot, tcp_pos = tcp[:3, :3], tcp[:3, 3]
        centre = tcp_pos + tcp_rot @ obs["tcp_to_date"]
        w, x, y, z = obs["date_quat"]
        length_axis = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 0.0])  # the body's x axis, level
        pose = side_grasp_pose(centre, length_axis)
        above, pre = (waypoint[:3, 3] for waypoint in approach_poses(pose))

        def joints(points) -> list[np.ndarray]:
            nonlocal q
            path = []
            for point in points:
                pose[:3, 3] = point
                q = solve_ik(pose, q, tool_offset_m=TOOL_OFFSET_M)
                path.append(q)
            return path

        # Above the pre-grasp, down to it, then 5 mm steps along the approach: a straight line for the pads.
        up = np.array([0.0, 0.0, 1.0])
        self.reach = joints([above, *np.linspace(pre, centre, 17)])
        self.lift = joints([centre + h * up for h in np.linspace(0.005, self.lift_m, 8)])
        self.close_from = float(np.floor(pos_of_width(obs["fruit_size_m"][0] + 0.004)))

    def _follow(self, path: list[np.ndarray], q: np.ndarray) -> np.ndarray:
        """Joint speeds towards the path's first waypoint; the waypoint is dropped once reached."""
        tolerance = 1e-3 if len(path) == 1 else 5e-3
        if path and np.abs(path[0] - q).max() < tolerance:
            path.pop(0)
        if not path:
            return np.zeros(ARM_JOINTS)
        vmax = self.config.max_joint_speed_rad_s
        return np.clip(self.gain * (path[0] - q), -vmax, vmax) / vmax

    def __call__(self, timestep) -> np.ndarray:
        obs = timestep.observation
        if self.phase == "plan":
            self._plan(obs)
            self.phase = "reach"
        q, speeds = obs["arm_qpos"], np.zeros(ARM_JOINTS)
        if self.phase == "reach":
            speeds = self._follow(self.reach, q)
            if not self.reach:
                self.phase = "close"
        elif self.phase == "close":
            self._ticks += 1
            if obs["load_cell_n"][0] >= self.hold_force_n:
                self.phase = "lift"
            elif self.pos < self.close_from:
                self.pos = self.close_from
            elif self._ticks % self.steps_per_count == 0:
                self.pos += 1
        elif self.phase == "lift":
            speeds = self._follow(self.lift, q)
            if not self.lift:
                self.phase = "hold"
        return np.append(speeds, gripper_action(self.pos))
