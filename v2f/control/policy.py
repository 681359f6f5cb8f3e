"""Grasp policies, resolved from their names in one place: the campaign, `v2f run --policy` and the hardware
backend all call `resolve_policy`.

- `v2f`: the proposed model's set-point (safety factor x lower-bound F_y, refused below the Coulomb margin).
- `v2f-paper`: the same envelope on the paper-faithful model (`V2FModel`), open loop.
- `v2f-least`: the proposed model's envelope, gripped at its floor: the least force the slip margin allows
  (slip_margin_required x F_slip), refused where that lies above the safety factor x lower-bound F_y.
- `v2f-refine`: `v2f`, then in-hand refinement of F_y from the closing curve (`v2f.control.refine`).
- `fixed:<N>`: vision-blind, N newtons for every fruit; only the gripper's own force limit stops it.
- `oracle`: knows the fruit's true bioyield force, mass and pad friction (the twin only): an upper bound.
- `learned:<DIR>`: `v2f`'s set-point, with the motions of the behaviour-cloning policy in DIR (`v2f train-bc`,
  `v2f.control.learned`) in place of the scripted ones.

A model policy's name may end in `:p<P>`, e.g. `v2f-least:p20`: it starts from the lower bound at percentile P of the
predicted yield stress instead of the envelope's `lower_bound_percentile` (5), so one campaign can hold every point
of the trade-off between refusals and damage.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

from v2f.errors import InputError
from v2f.model.proposed import V2FProposed
from v2f.model.setpoint import LIMITS, GraspEnvelopeConfig, SetPoint
from v2f.physics.slip import coulomb_min_grip_force_n
from v2f.robot.gripper_2f85 import FORCE_RANGE_N

MODELS = ("proposed", "paper")  # the trained models a policy can start from
MODEL_POLICIES = ("v2f", "v2f-paper", "v2f-least", "v2f-refine")
NAMES = (*(f"{name}[:p<P>]" for name in MODEL_POLICIES), "fixed:<N>", "oracle", "learned:<DIR>")


@dataclass(frozen=True)
class FruitTruth:
    """What only the twin knows about a fruit: the oracle's inputs."""

    bioyield_force_n: float  # the constitutive model's quasi-static force at its bioyield deformation
    mass_kg: float
    friction_coefficient: float


@dataclass(frozen=True)
class Policy:
    name: str
    model: str = "proposed"  # which trained model predicts (every policy records the prediction)
    fixed_force_n: float = 0.0  # > 0: vision-blind, this force for every fruit
    oracle: bool = False
    refine: bool = False
    least_force: bool = False  # grip at the envelope's floor, not at its bioyield side
    lower_bound_percentile: float | None = None  # replaces the envelope's when set
    learned_dir: str | None = None  # a behaviour-cloning policy's directory: it moves the arm and the gripper

    @property
    def uses_envelope(self) -> bool:
        """Whether the envelope's assumptions (density, friction) enter this policy's force."""
        return self.fixed_force_n <= 0 and not self.oracle

    def envelope_for(self, envelope: GraspEnvelopeConfig) -> GraspEnvelopeConfig:
        """The envelope this policy predicts and refines under."""
        if self.lower_bound_percentile is None:
            return envelope
        return replace(envelope, lower_bound_percentile=self.lower_bound_percentile)

    def check_model(self, model: object) -> None:
        """Refuse, before any device moves, a model this policy cannot run on."""
        if self.refine and not isinstance(model, V2FProposed):
            raise InputError(
                f"--policy {self.name}: the in-hand refinement needs V2F (proposed), whose stiffness spread it "
                "updates; this model is the paper-faithful one"
            )

    def decide(self, predicted: SetPoint, envelope: GraspEnvelopeConfig, truth: FruitTruth | None) -> SetPoint:
        """The set-point this policy grips at, from the model's prediction (and the truth, for the oracle)."""
        if self.fixed_force_n > 0:
            return replace(
                predicted,
                F_set_N=self.fixed_force_n,
                feasible=True,
                reason=f"{self.name}: {self.fixed_force_n} N for every fruit",
            )
        if self.oracle:
            if truth is None:
                raise InputError("--policy oracle: needs the twin's truth (the sim backend only)")
            f_set, reason = oracle_force_n(truth, envelope)
            return replace(predicted, F_set_N=f_set, feasible=f_set > 0, reason=reason)
        if self.least_force and predicted.feasible:
            return least_force_setpoint(predicted, envelope, self.name)
        return predicted

    def force_limit_n(self, setpoint: SetPoint, truth: FruitTruth | None) -> float:
        """Abort and open above this force while closing."""
        if self.fixed_force_n > 0:
            return FORCE_RANGE_N[0]  # a vision-blind gripper knows no yield force: the 2F-85's lowest FOR limit
        if self.oracle and truth is not None:
            return truth.bioyield_force_n
        return setpoint.F_y_N


def least_force_setpoint(predicted: SetPoint, envelope: GraspEnvelopeConfig, name: str) -> SetPoint:
    """The feasible set-point moved to the envelope's floor, slip_margin_required x F_slip: every newton above it
    buys slip margin the Coulomb check does not need and spends the bioyield margin an over-predicted F_y needs."""
    f_set = envelope.slip_floor_n(predicted.F_slip_N)
    return replace(
        predicted,
        F_set_N=f_set,
        slip_margin=envelope.slip_margin_required,
        bioyield_margin=predicted.F_y_N / f_set,
        reason=(
            f"{name}: {envelope.slip_margin_required:g} x F_slip {predicted.F_slip_N:.3f} N, below the safety factor x "
            f"lower-bound F_y {predicted.F_set_N:.3f} N"
        ),
    )


def oracle_force_n(truth: FruitTruth, envelope: GraspEnvelopeConfig) -> tuple[float, str]:
    """(F_set, reason): the geometric mean of the true Coulomb minimum x the slip margin and the safety factor x the
    true F_y (equal ratios to slip and to bioyield); 0 when that interval is empty."""
    f_slip = float(coulomb_min_grip_force_n(truth.mass_kg, truth.friction_coefficient, envelope.max_acceleration_m_s2))
    low = envelope.slip_floor_n(f_slip)
    high = envelope.safety_factor * truth.bioyield_force_n
    if low > high:
        return 0.0, f"oracle: no force between {low:.3f} N (slip) and {high:.3f} N (bioyield)"
    return math.sqrt(low * high), f"oracle: between {low:.3f} N (slip) and {high:.3f} N (bioyield)"


def resolve_policy(name: str, source: str = "--policy", also: tuple[str, ...] = ()) -> Policy:
    """The policy called `name`; `also` lists names the caller accepts besides these (for the error message)."""
    base, marker, percentile = name.partition(":p")
    if marker and base in MODEL_POLICIES:
        low, high = LIMITS["lower_bound_percentile"]
        p = float(percentile) if re.fullmatch(r"\d+(\.\d+)?", percentile) else math.nan  # one spelling per arm
        if not low < p <= high:
            raise InputError(f"{source}: {name!r}: :p<P> needs a percentile {low:g} < P <= {high:g}")
        return replace(resolve_policy(base, source), name=name, lower_bound_percentile=p)
    if name == "v2f":
        return Policy(name)
    if name == "v2f-paper":
        return Policy(name, model="paper")
    if name == "v2f-least":
        return Policy(name, least_force=True)
    if name == "v2f-refine":
        return Policy(name, refine=True)
    if name == "oracle":
        return Policy(name, oracle=True)
    if name.startswith("learned:"):
        directory = name.removeprefix("learned:")
        if not (Path(directory) / "metadata.json").is_file():
            raise InputError(f"{source}: {name!r}: {directory!r} is not a learned policy's directory (v2f train-bc)")
        return Policy(name, learned_dir=directory)
    if name.startswith("fixed:"):
        try:
            force = float(name.removeprefix("fixed:"))
        except ValueError:
            force = math.nan
        if not 0 < force < FORCE_RANGE_N[0]:
            raise InputError(f"{source}: {name!r}: fixed:<N> needs a force 0 < N < {FORCE_RANGE_N[0]:g} newtons")
        return Policy(name, fixed_force_n=force)
    raise InputError(f"{source}: unknown policy {name!r}; expected one of {', '.join((*NAMES, *also))}")
