"""Typed configuration of the twin scene (TOML section [scene]; SI units, positions in the world frame)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from v2f.config import ranged
from v2f.errors import InputError
from v2f.robot.camera import FOCAL_PER_SIDE
from v2f.robot.pads import pad_rig

MAX_RENDER_SIDE_PX = 4096  # the offscreen framebuffer's limit on common GL drivers
# Each size and scale of the scene within what a bench cell can be (m, or ratios); a 0 or an absurd size fails
# MuJoCo's compiler or renderer far from its cause.
RANGES = {
    "table_height_m": (0.3, 1.5),
    "stand_height_m": (0.01, 0.5),
    "stand_width_m": (0.002, 0.2),
    "stand_length_m": (0.01, 0.5),
    "density_scale": (0.1, 10.0),
    "stiffness_scale": (0.1, 10.0),
    "impratio": (1.0, 1000.0),
    "camera_baseline_m": (0.001, 2.0),
    "camera_jitter_m": (0.0, 0.1),
    "light_jitter": (0.0, 1.0),
}


@dataclass(frozen=True)
class SceneConfig:
    timestep_s: float = 0.0005  # the stiffest calibrated fruit contact needs it (see contact.py)
    table_height_m: float = 0.75
    robot_base_m: tuple[float, float, float] = (0.0, 0.0, 0.75)
    pick_stand_m: tuple[float, float] = (0.8, -0.05)  # stand centre on the table (x, y)
    place_stand_m: tuple[float, float] = (0.8, 0.05)
    stand_height_m: float = 0.06  # lifts the date so the gripper's housing (60 mm across) clears the table
    stand_width_m: float = 0.012  # narrower than any date, so the pads reach below its equator
    stand_length_m: float = 0.05
    pad_friction: float = 0.3  # pad-date Coulomb friction (the paper's mu)
    pads: str = "foam"  # the rig's pads (`v2f.robot.pads`): foam, acrylic, or a layer stiffness in N/m
    stand_friction: float = 0.6
    impratio: float = 50.0  # stiff friction relative to the soft, calibrated normal direction
    density_scale: float = 1.0  # domain randomisation: the fruit's mass
    stiffness_scale: float = 1.0  # domain randomisation: the fruit's moduli (its bioyield pressure is kept)
    # ZED-like stereo pair (ZED Mini at VGA): intrinsics in pixels, baseline along the image x axis.
    camera_width: int = 672
    camera_height: int = 376
    camera_fx: float = 366.0
    camera_fy: float = 366.0
    camera_cx: float = 336.0
    camera_cy: float = 188.0
    camera_baseline_m: float = 0.063
    # Straight down from 0.22 m over the pick stand (the place stand is in view too); the arm grasps from the
    # side, below the camera. On the optical axis the silhouette's width is the fruit's caliper width.
    camera_position_m: tuple[float, float, float] = (0.8, -0.05, 1.045)  # middle of the pair
    camera_target_m: tuple[float, float, float] = (0.8, -0.05, 0.82)
    camera_up_m: tuple[float, float, float] = (1.0, 0.0, 0.0)  # world direction that is up in the image
    camera_jitter_m: float = 0.0  # random offset of the camera position per scene (domain randomisation)
    light_jitter: float = 0.0  # random relative change of the light intensities
    shadows: bool = True

    def _check_view(self, source: str) -> None:
        """The camera looks somewhere, with an up direction off its axis, and the pick stand's top is in its field
        of view (else no fruit is ever seen, and the failure surfaces far from its cause)."""
        position = np.array(self.camera_position_m, float)
        axis = np.array(self.camera_target_m, float) - position
        up = np.array(self.camera_up_m, float)
        if np.linalg.norm(axis) < 1e-3 or np.linalg.norm(np.cross(axis, up)) < 1e-6 * np.linalg.norm(axis):
            raise InputError(
                f"{source}: camera_target_m must differ from camera_position_m, and camera_up_m from the view axis"
            )
        stand = np.array([*self.pick_stand_m, self.table_height_m + self.stand_height_m])
        to_stand = stand - position
        angle = np.arccos(np.clip(axis @ to_stand / (np.linalg.norm(axis) * np.linalg.norm(to_stand)), -1, 1))
        half_diagonal = np.arctan(
            np.hypot(self.camera_width, self.camera_height) / 2 / min(self.camera_fx, self.camera_fy)
        )
        if angle > half_diagonal:
            raise InputError(
                f"{source}: the pick stand lies {np.degrees(angle):.0f} degrees off the camera's axis, outside its "
                f"{np.degrees(half_diagonal):.0f}-degree half view: point camera_target_m at it"
            )

    def __post_init__(self) -> None:
        """Every scene is checked once, where it is made (from TOML, --set or code)."""
        source = "scene"
        if not 1e-4 <= self.timestep_s <= 5e-3:
            raise InputError(f"{source}: timestep_s must lie in [1e-4, 5e-3] s, got {self.timestep_s}")
        for name, (low, high) in RANGES.items():
            ranged(f"{source}: {name}", getattr(self, name), float, low, high)
        for name in ("camera_width", "camera_height"):
            ranged(f"{source}: {name}", getattr(self, name), int, 16, MAX_RENDER_SIDE_PX)
        side = max(self.camera_width, self.camera_height)
        for name in ("camera_fx", "camera_fy"):
            ranged(f"{source}: {name}", getattr(self, name), float, FOCAL_PER_SIDE[0] * side, FOCAL_PER_SIDE[1] * side)
        if not (0 <= self.camera_cx <= self.camera_width and 0 <= self.camera_cy <= self.camera_height):
            raise InputError(f"{source}: the camera's principal point lies outside its image")
        self._check_view(source)
        pad_rig(self.pads, f"{source}.pads")
        if self.pad_friction <= 0 or self.stand_friction <= 0:
            raise InputError(f"{source}: friction coefficients must be positive")
