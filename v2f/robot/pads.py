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

from v2f.errors import InputError

DEFAULT_PADS = "foam"
# The pads' silicone facing on a date's skin: the twin's contact friction and the Coulomb minimum's coefficient
# in every episode, so that the two agree (the paper's envelope assumes 0.3, `GraspEnvelopeConfig`'s default).
PAD_FRICTION = 0.5
FOAM_STIFFNESS_N_M = 500.0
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
