"""The gripper's pads, as the rig has them: what sits between each pad and its load cell.

- `foam`: a 500 N/m layer (this project's rig). One POS count (0.19 mm per finger) then adds at most ~0.1 N on a
  fruit, fine enough to stop near a 0.3 N set-point, and the in-hand refinement subtracts the layer's compression.
- `acrylic`: the paper's "custom acrylic gripper pads", rigid: every count of the finger indents the fruit.
- a stated layer stiffness in N/m (e.g. `2000`), within STATED_STIFFNESS_RANGE_N_M.

The twin builds the layer (`v2f.sim.gripper`); the controller's refinement reads its compliance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from v2f.errors import InputError
from v2f.robot.so3 import dot3, matvec3, rotation_product, so3_exp

DEFAULT_PADS = "foam"
# The pads' silicone facing on a date's skin: the twin's contact friction and the Coulomb minimum's coefficient
# in every episode, so that the two agree (the paper's envelope assumes 0.3, `GraspEnvelopeConfig`'s default).
PAD_FRICTION = 0.5
FOAM_STIFFNESS_N_M = 500.0
PAD_MASS_KG = 0.01  # the instrumented pad with its facing: what its load cell carries in front of it
# The instrumented (left) pad's load-cell axis in the tool frame: into the grasp, so that a squeeze reads positive.
LOAD_CELL_AXIS_TOOL = (0.0, -1.0, 0.0)
STANDARD_GRAVITY_M_S2 = 9.80665
# The twin integrates the layer's spring explicitly on a 10 g pad at a 0.5 ms step: sqrt(k / m) dt stays below 0.7
# up to 2e4 N/m. Above that, `acrylic` models the layer as rigid.
STATED_STIFFNESS_RANGE_N_M = (50.0, 20_000.0)


@dataclass(frozen=True)
class PadRig:
    name: str
    layer_stiffness_n_m: float  # inf: rigid

    @property
    def rigid(self) -> bool:
        return math.isinf(self.layer_stiffness_n_m)

    @property
    def compliance_m_n(self) -> float:
        """Layer compression per newton of pad force (m/N): 0 for rigid pads."""
        return 1.0 / self.layer_stiffness_n_m


def episode_pads(controller_pads: str, scene_pads: str = DEFAULT_PADS) -> str:
    """The one rule for the pads an episode's controller assumes: its own `controller.pads`; empty, the rig its scene
    builds (the twin's, the emulated cell's); a real cell has no scene and gets the default rig."""
    return controller_pads or scene_pads or DEFAULT_PADS


def pad_rig(text: str, source: str = "pads") -> PadRig:
    """The rig called `text`: foam, acrylic, or a layer stiffness in N/m."""
    if text == "foam":
        return PadRig(text, FOAM_STIFFNESS_N_M)
    if text == "acrylic":
        return PadRig(text, math.inf)
    try:
        stiffness = float(text)
    except ValueError:
        stiffness = math.nan
    low, high = STATED_STIFFNESS_RANGE_N_M
    if not low <= stiffness <= high:
        raise InputError(f"{source}: {text!r}: expected foam, acrylic or a layer stiffness {low:g} to {high:g} N/m")
    return PadRig(f"{stiffness:g}", stiffness)


def weighing_rotation(tool_rotation: np.ndarray) -> np.ndarray:
    """The tool's rotation, turned about its approach axis or its other axis normal to the load cell's, so that the
    cell's axis points as high as such a turn can: the cell then carries (nearly) its pad's whole weight. ValueError
    when that is short of 0.99 of straight up (from a pose with both axes steep)."""
    axis_world = matvec3(tool_rotation, np.array(LOAD_CELL_AXIS_TOOL))
    best = None
    for turn_axis in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):  # both normal to the cell's axis
        normal = matvec3(tool_rotation, np.cross(turn_axis, LOAD_CELL_AXIS_TOOL))
        # The turned axis is axis cos(t) + normal sin(t); its height is highest at t = atan2(normal_z, axis_z).
        reach = math.hypot(float(normal[2]), float(axis_world[2]))
        if best is None or reach > best[0] + 1e-9:
            best = (reach, turn_axis * math.atan2(float(normal[2]), float(axis_world[2])))
    reach, turn = best
    if reach < 0.99:
        raise ValueError("no turn about a free tool axis points the load cell up from this pose")
    return rotation_product(tool_rotation, so3_exp(turn))


def pad_weight_n(tool_rotation: np.ndarray, pad_mass_kg: float = PAD_MASS_KG) -> float:
    """What the load cell reads of its own pad at `tool_rotation`: the weight's component along its axis (N)."""
    up = dot3(matvec3(tool_rotation, np.array(LOAD_CELL_AXIS_TOOL)), np.array([0.0, 0.0, 1.0]))
    return pad_mass_kg * STANDARD_GRAVITY_M_S2 * up
