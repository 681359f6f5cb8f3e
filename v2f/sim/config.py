"""Typed configuration of the twin scene (TOML section [scene]; SI units, positions in the world frame)."""

from __future__ import annotations

from dataclasses import dataclass

from v2f.errors import InputError
from v2f.robot.pads import pad_rig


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

    def __post_init__(self) -> None:
        """Every scene is checked once, where it is made (from TOML, --set or code)."""
        source = "scene"
        if not 1e-4 <= self.timestep_s <= 5e-3:
            raise InputError(f"{source}: timestep_s must lie in [1e-4, 5e-3] s, got {self.timestep_s}")
        if self.camera_width < 16 or self.camera_height < 16 or self.camera_fx <= 0 or self.camera_fy <= 0:
            raise InputError(f"{source}: camera resolution and focal lengths must be positive")
        pad_rig(self.pads, f"{source}.pads")
        if self.pad_friction <= 0 or self.stand_friction <= 0:
            raise InputError(f"{source}: friction coefficients must be positive")
