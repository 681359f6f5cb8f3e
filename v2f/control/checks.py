"""What an episode is judged by: one typed record for the twin's episodes, the campaign's rollouts and the cell's
runs. A check that could not be made (no set-point, no release, no twin to measure in) is None and is left out of
the JSON, so old result files and new ones read alike."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from v2f.control.controller import EpisodeLog, place_position_m
from v2f.model.setpoint import GraspEnvelopeConfig
from v2f.physics.slip import slip_margin
from v2f.schema import of_dataclass


@dataclass(frozen=True)
class EpisodeChecks:
    outcome: str  # the controller's: "placed", "refused", "released", "aborted"; "lost" when the re-scan finds no fruit
    reason: str
    hold_force_N: float | None = None
    slip_margin: float | None = None  # Coulomb: hold force over the minimum at the transport's acceleration
    coulomb_ok: bool | None = None
    simulated_slip_mm: float | None = None  # the twin's fruit against the pads, lift to release
    slip: bool | None = None
    drop: bool | None = None
    peak_deformation_mm: float | None = None
    bioyield_deformation_mm: float | None = None
    peak_contact_force_N: float | None = None
    peak_pressure_kPa: float | None = None
    bioyield_pressure_kPa: float | None = None
    bioyield_force_N: float | None = None  # the fruit's true F_y (the twin's constitutive model)
    bioyield_margin: float | None = None  # bioyield over peak pressure
    damage: bool | None = None
    residual_mm: float | None = None
    residual_over_bioyield_deformation: float | None = None
    rescan_residual_mm: float | None = None  # the same, measured by vision on the re-scan
    seen_on_place_stand: bool | None = None  # the cell's evidence: the re-scan found the fruit where it was placed
    mujoco_warnings: int | None = None  # the twin's: MuJoCo's warnings during the episode (NaN or huge QACC, ...)
    success: bool = False

    def to_json(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}


CHECKS_SCHEMA = of_dataclass(EpisodeChecks, omit_none=True)  # what `EpisodeChecks.to_json` writes

PLACE_TOLERANCE_M = 0.02  # the re-scanned fruit's centre from the place position, in the table's plane


def seen_on_place_stand(log: EpisodeLog, place_offset_m) -> bool:
    """Whether the re-scan found the fruit within PLACE_TOLERANCE_M of where the controller placed it (a fruit
    dropped on the way is not there, whatever the controller's outcome says)."""
    if log.rescan is None or log.grasp_pose is None:
        return False
    place = place_position_m(log.grasp_pose, place_offset_m)
    return math.dist(log.rescan.centre_m[:2], place[:2]) < PLACE_TOLERANCE_M


def grip_checks(log: EpisodeLog, envelope: GraspEnvelopeConfig) -> dict:
    """The checks any backend can make from the controller's log: the hold force and its Coulomb margin (empty
    without a set-point or when the controller refused)."""
    if log.setpoint is None or log.outcome == "refused":
        return {}
    # At the acceleration the transport used (the policy's), or the envelope's a_max before the closing ended.
    accel = envelope.max_acceleration_m_s2 if log.transport_accel_m_s2 is None else log.transport_accel_m_s2
    margin = float(slip_margin(log.hold_force_n, log.setpoint.mass_g / 1000, envelope.friction_coefficient, accel))
    return {"hold_force_N": log.hold_force_n, "slip_margin": margin, "coulomb_ok": margin >= 1.0}
