"""What an episode is judged by: one typed record for the twin's episodes, the campaign's rollouts and the cell's
runs. A check that could not be made (no set-point, no release, no twin to measure in) is None and is left out of
the JSON, so old result files and new ones read alike."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from v2f.control.controller import EpisodeLog
from v2f.model.setpoint import GraspEnvelopeConfig
from v2f.physics.slip import slip_margin


@dataclass(frozen=True)
class EpisodeChecks:
    outcome: str  # the controller's: "placed", "refused", "aborted"
    reason: str
    hold_force_N: float | None = None
    slip_margin: float | None = None  # Coulomb: hold force over the minimum at a_max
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
    success: bool = False

    def to_json(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}


def grip_checks(log: EpisodeLog, envelope: GraspEnvelopeConfig) -> dict:
    """The checks any backend can make from the controller's log: the hold force and its Coulomb margin (empty
    without a set-point or when the controller refused)."""
    if log.setpoint is None or log.outcome == "refused":
        return {}
    margin = float(
        slip_margin(
            log.hold_force_n, log.setpoint.mass_g / 1000, envelope.friction_coefficient, envelope.max_acceleration_m_s2
        )
    )
    return {"hold_force_N": log.hold_force_n, "slip_margin": margin, "coulomb_ok": margin >= 1.0}
