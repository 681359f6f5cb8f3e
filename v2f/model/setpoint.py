"""From a predicted yield stress to a grasp force set-point that is safe by construction.

F_y = sigma A0 with A0 the projected area (the paper's sigma = F / A0). The set-point F_set = safety_factor * F_y
at a one-sided lower bound of sigma (95 % unless the envelope's lower_bound_percentile says otherwise; calibrated for how eps_y was obtained: measured, or the group's prior
when only a camera saw the fruit); it must clear the Coulomb minimum F_slip = m (g + a_max) / (2 mu) by the
required margin, else the grasp is refused. A fruit outside the model's training domain (a group it never saw, a size
or eps_y beyond RANGE_FACTOR x its data's range) or envelope settings outside LIMITS are refused before any force is
set.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from v2f.errors import Refusal
from v2f.model.conformal import LOWER_BOUND_PERCENTILE
from v2f.model.proposed import V2FProposed
from v2f.model.v2f_model import V2FModel
from v2f.physics.slip import coulomb_min_grip_force_n

FloatOrArray = float | np.ndarray


@dataclass(frozen=True)
class GraspEnvelopeConfig:
    safety_factor: float = 0.9  # fraction of the lower-bound yield force
    density_g_cm3: float = 1.0  # fruit density for the mass from V0
    friction_coefficient: float = 0.3  # the paper's conservative mu_s
    max_acceleration_m_s2: float = 0.5  # transport a_max (slow pick-and-place)
    slip_margin_required: float = 1.5  # F_set must exceed this multiple of F_slip
    # The percentile of the predicted yield stress the set-point starts from: the accepted chance that the fruit's
    # yield stress lies below it (5: the one-sided 95 % bound). Higher grips more fruits and damages more.
    lower_bound_percentile: float = LOWER_BOUND_PERCENTILE

    def __post_init__(self) -> None:
        """The one validation of the envelope, wherever it is made (predict, run, demo, campaign, the hw backend)."""
        if problem := envelope_problem(self):
            raise Refusal(problem)

    def slip_floor_n(self, f_slip_n: float) -> float:
        """The least set-point the envelope accepts (N): the required multiple of the Coulomb minimum."""
        return self.slip_margin_required * f_slip_n


# Plausible bounds of each envelope setting: outside them the set-point's guarantee (F_slip margin <= F_set <= F_y)
# no longer follows from the envelope's arithmetic. A date's flesh is 1.0-1.4 g/cm3; rubber pads on a waxy skin
# grip with mu 0.1-1.5.
LIMITS = {
    "safety_factor": (0.0, 1.0),  # (0, 1]: never above the lower-bound yield force
    "density_g_cm3": (0.5, 2.0),
    "friction_coefficient": (0.05, 1.5),
    "max_acceleration_m_s2": (0.0, 20.0),  # (0, 20]
    "slip_margin_required": (1.0, 10.0),
    "lower_bound_percentile": (0.0, 50.0),  # (0, 50]: never above the median prediction
}


def stress_force_n(stress_kpa: FloatOrArray, area_cm2: FloatOrArray) -> FloatOrArray:
    """The force (N) of a stress (kPa) over the projected area (cm^2), elementwise: kPa x cm^2 = 0.1 N."""
    return stress_kpa * area_cm2 * 0.1


def envelope_problem(config: GraspEnvelopeConfig) -> str | None:
    """Why these envelope settings cannot keep the set-point's guarantee, or None when they can."""
    for name, (low, high) in LIMITS.items():
        value = getattr(config, name)
        open_low = name in ("safety_factor", "max_acceleration_m_s2", "lower_bound_percentile")
        if not (low < value <= high if open_low else low <= value <= high):
            return f"unsafe envelope: {name} {value:g} lies outside {'(' if open_low else '['}{low:g}, {high:g}]"
    return None


@dataclass(frozen=True)
class SetPoint:
    inputs: dict
    E_kPa: float
    nu: float
    sigma_H_raw_kPa: float
    hertz_scale: float
    sigma_H_kPa: float
    r_hat_kPa: float
    sigma_hat_kPa: float
    sigma_interval_kPa: tuple[float, float]  # two-sided 90 %
    sigma_lower_bound_kPa: float  # one-sided, at the envelope's lower_bound_percentile: the set-point's basis
    eps_y_from_prior: bool  # eps_y was the group's prior, not measured: the bounds are calibrated for that
    E_star_log_sd: float | None  # the model's spread of log E* error on its training rows (the proposed model only)
    F_y_E_star_slope: float | None  # d log F_y / d log E* given the camera's inputs (the proposed model only)
    area_cm2: float
    mass_g: float
    F_y_N: float
    F_y_lower_N: float
    F_set_N: float
    F_slip_N: float
    slip_margin: float  # F_set / F_slip
    bioyield_margin: float | None  # F_y / F_set; None when F_set is zero
    feasible: bool
    reason: str
    envelope: dict

    def to_json(self) -> dict:
        return asdict(self)


def compute_setpoint(
    model: V2FModel | V2FProposed, row: dict, config: GraspEnvelopeConfig, eps_y_from_prior: bool
) -> SetPoint:
    """Set-point for one fruit described by the dataset's feature columns, its eps_y measured or (`eps_y_from_prior`)
    the group's prior; infeasible (F_set 0) out of the domain."""
    frame = pd.DataFrame([row])
    detail = model.predict_details(
        frame, source="measurement", eps_y_from_prior=eps_y_from_prior, lower_percentile=config.lower_bound_percentile
    ).iloc[0]
    out_of_domain = model.domain_.reason(row)  # the first guard; the twin's abort the second
    area_cm2 = float(row["A0_cm2"])
    mass_kg = config.density_g_cm3 * float(row["V0_cm3"]) / 1000.0
    f_y = stress_force_n(float(detail["sigma_hat_kPa"]), area_cm2)
    f_y_lower = stress_force_n(max(float(detail["sigma_lower_bound_kPa"]), 0.0), area_cm2)
    f_set = 0.0 if out_of_domain else config.safety_factor * f_y_lower
    f_slip = float(coulomb_min_grip_force_n(mass_kg, config.friction_coefficient, config.max_acceleration_m_s2))
    slip_margin = f_set / f_slip
    feasible = out_of_domain is None and config.slip_floor_n(f_slip) <= f_set
    reason = out_of_domain or (
        "ok"
        if feasible
        else (
            f"infeasible envelope: set-point {f_set:.3f} N (safety factor {config.safety_factor} x lower-bound yield "
            f"force {f_y_lower:.3f} N) is below {config.slip_margin_required} x the Coulomb minimum {f_slip:.3f} N"
        )
    )
    return SetPoint(
        inputs=dict(row),
        E_kPa=float(detail["E_kPa"]),
        nu=float(detail["nu"]),
        sigma_H_raw_kPa=float(detail["sigma_H_raw_kPa"]),
        hertz_scale=float(detail["hertz_scale"]),
        sigma_H_kPa=float(detail["sigma_H_kPa"]),
        r_hat_kPa=float(detail["r_hat_kPa"]),
        sigma_hat_kPa=float(detail["sigma_hat_kPa"]),
        sigma_interval_kPa=(float(detail["sigma_lower_kPa"]), float(detail["sigma_upper_kPa"])),
        sigma_lower_bound_kPa=float(detail["sigma_lower_bound_kPa"]),
        eps_y_from_prior=eps_y_from_prior,
        E_star_log_sd=model.stiffness_log_sd_ if isinstance(model, V2FProposed) else None,
        F_y_E_star_slope=model.stiffness_slope_ if isinstance(model, V2FProposed) else None,
        area_cm2=area_cm2,
        mass_g=mass_kg * 1000.0,
        F_y_N=f_y,
        F_y_lower_N=f_y_lower,
        F_set_N=f_set,
        F_slip_N=f_slip,
        slip_margin=float(slip_margin),
        bioyield_margin=float(f_y / f_set) if f_set > 0 else None,
        feasible=bool(feasible),
        reason=reason,
        envelope=asdict(config),
    )
