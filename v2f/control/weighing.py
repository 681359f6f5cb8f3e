"""The load cell weighs its own pad at connect, before the tare and the first grasp: a wrong scale stops the session.

With the pads open and nothing between them, the cell reads the pad in front of it: m g times the height of its
axis. Read at home (the axis horizontal on the UR10e's home pose) and turned so that the axis points up, the two
readings differ by the pad's weight; no tare is needed. Against the pad's mass from the hardware config (weighed at
commissioning), a scale of 0, a flipped sign or a factor off by more than `SCALE_TOLERANCE` is a device fault.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from v2f.control.motion import move_joints
from v2f.robot.faults import DeviceFault
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.interfaces import Robot
from v2f.robot.pads import pad_weight_n, weighing_rotation
from v2f.robot.ur10e import solve_ik, tool_pose

# A 10 g pad weighs 98 mN; the lab's 4 mN noise over ~50 samples leaves < 1 mN: 15 % is a wrong scale, not noise.
SCALE_TOLERANCE = 0.15
SETTLE_S = 0.3  # the pad's layer rings after a turn
AVERAGE_S = 0.25
TURN_SPEED_RAD_S, TURN_ACCEL_RAD_S2 = 1.5, 3.0  # one wrist joint, a quarter turn, well inside the UR10e's limits


class ScaleCheckFailed(DeviceFault):
    """The load cell misweighs its own pad: its scale (or its wiring) is wrong."""


@dataclass(frozen=True)
class Weighing:
    pad_mass_kg: float  # from the config
    weighed_kg: float  # by the load cell

    @property
    def ratio(self) -> float:
        return self.weighed_kg / self.pad_mass_kg

    def summary(self) -> str:
        return f"the load cell weighs its pad at {self.weighed_kg * 1e3:.2f} g, of {self.pad_mass_kg * 1e3:.2f} g"


def _mean_force_n(robot: Robot, seconds: float) -> float:
    """The load cell's mean over `seconds` of distinct readings, the arm held (and watched) meanwhile."""
    readings: dict[float, float] = {}
    robot.wait(SETTLE_S)
    end = robot.clock.now() + seconds
    while robot.clock.now() < end:
        robot.send_action(robot.hold())
        reading = robot.load_cell.observe()
        readings[reading.timestamp_s] = reading.force_n
    return float(np.mean(list(readings.values())))


def _turn_to(robot: Robot, q: np.ndarray) -> None:
    if not move_joints(robot, q, TURN_SPEED_RAD_S, TURN_ACCEL_RAD_S2):
        raise DeviceFault("arm: the load cell's weighing turn did not settle")


def weigh_pad(robot: Robot, home_q: np.ndarray, pad_mass_kg: float) -> Weighing:
    """Read the pad at home and turned cell-up, back home; ScaleCheckFailed when the two disagree with its mass."""
    home_q = np.asarray(home_q, float)
    home = tool_pose(home_q, TOOL_OFFSET_M)
    turned = home.copy()
    try:
        turned[:3, :3] = weighing_rotation(home[:3, :3])
        turned_q = solve_ik(turned, home_q, tool_offset_m=TOOL_OFFSET_M)
    except ValueError as exc:
        raise DeviceFault(f"load cell: no weighing turn from the home pose ({exc})") from None
    _turn_to(robot, home_q)
    at_home = _mean_force_n(robot, AVERAGE_S)
    _turn_to(robot, turned_q)
    cell_up = _mean_force_n(robot, AVERAGE_S)
    _turn_to(robot, home_q)
    expected_n = pad_weight_n(turned[:3, :3], pad_mass_kg) - pad_weight_n(home[:3, :3], pad_mass_kg)
    weighing = Weighing(pad_mass_kg, (cell_up - at_home) / expected_n * pad_mass_kg)
    if not abs(weighing.ratio - 1.0) <= SCALE_TOLERANCE:
        raise ScaleCheckFailed(
            f"load cell: scale check failed: {weighing.summary()} ([loadcell] pad_mass_g), more than "
            f"{SCALE_TOLERANCE:.0%} apart: check [loadcell] scale and the cell's wiring"
        )
    return weighing
