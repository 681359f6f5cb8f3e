"""Grasp policies: one class each, resolved from their names in one place (`resolve_policy`: the campaign,
`v2f run --policy` and the hardware backend all call it). A policy answers four questions: the set-point, the
closing's force limit, the closing and motion schedule, and the transport acceleration.

- `v2f`: the proposed model's set-point (safety factor x lower-bound F_y, refused below the Coulomb margin).
- `v2f-paper`: the same envelope on the paper-faithful model (`V2FModel`), open loop.
- `v2f-least`: the proposed model's envelope, gripped at its floor: the least force the slip margin allows
  (slip_margin_required x F_slip), refused where that lies above the safety factor x lower-bound F_y.
- `v2f-refine`: `v2f`, then in-hand refinement of F_y from the closing curve (`v2f.control.refine`).
- `v2f-probe`: `v2f`, then an in-hand decision on the closing's first counts (`GraspController.close`): a fruit
  vision refuses for its envelope is touched and probed below the Coulomb minimum and its set-point, and every fruit's
  bound follows the measured stiffness (`v2f.model.in_hand`): grip inside the new bounds, release the fruit, or set it
  aside when its stiffness lies outside what the bound was calibrated on.
- `fixed:<N>`: vision-blind, N newtons for every fruit; only the gripper's own force limit stops it.
- `oracle`: knows the fruit's true bioyield force, mass and pad friction (the twin only): an upper bound.
- `learned:<DIR>`: `v2f`'s set-point, with the motions of the behaviour-cloning policy in DIR (`v2f train-bc`,
  `v2f.control.learned`) in place of the scripted ones.

Modifiers, in this order:
- `:p<P>` (model policies), e.g. `v2f-least:p20`: start from the lower bound at percentile P of the predicted yield
  stress instead of the envelope's `lower_bound_percentile` (5), so one campaign can hold every point of the
  trade-off between refusals and damage.
- `+fast` (any policy): move at the cell's motion limits (`[controller] cell`, a preset of `CELL_PRESETS` in
  `v2f.robot.ur10e`: collaborative or fenced) instead of the
  controller's configured speeds, close in one request until near the fruit, and transport each fruit at the largest
  acceleration its hold force keeps the required slip margin at (`transport_acceleration_m_s2`).

A new policy is one class here with `@register`, and its test.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import ClassVar

from v2f.errors import InputError
from v2f.model.proposed import V2FProposed
from v2f.model.setpoint import LIMITS, GraspEnvelopeConfig, SetPoint
from v2f.physics.slip import coulomb_min_grip_force_n, max_acceleration_at_margin_m_s2
from v2f.robot.gripper_2f85 import FORCE_RANGE_N
from v2f.robot.ur10e import CELL_PRESETS, DEFAULT_CELL, CellLimits

FAST = "+fast"


@dataclass(frozen=True)
class FruitTruth:
    """What only the twin knows about a fruit: the oracle's inputs."""

    bioyield_force_n: float  # the constitutive model's quasi-static force at its bioyield deformation
    mass_kg: float
    friction_coefficient: float


@dataclass(frozen=True)
class MotionLimits:
    """How fast the controller moves: the one definition of its speeds (`ControllerConfig`'s keys derive from it)."""

    joint_speed_rad_s: float = 1.0
    joint_accel_rad_s2: float = 2.0
    linear_speed_m_s: float = 0.08
    free_accel_m_s2: float = 0.5  # straight lines with the gripper empty (a fruit in hand: the policy's transport)

    def __post_init__(self) -> None:
        values = [getattr(self, f.name) for f in fields(MotionLimits)]
        if not all(isinstance(v, int | float) and math.isfinite(v) and v > 0 for v in values):
            raise InputError("controller: speeds, accelerations and the settle time must be positive")

    @classmethod
    def of(cls, config: MotionLimits) -> MotionLimits:
        """The limits part of `config` (a `ControllerConfig`)."""
        return cls(**{f.name: getattr(config, f.name) for f in fields(cls)})


@dataclass(frozen=True)
class Schedule:
    """How the controller moves: joint moves and straight lines without a fruit in hand, and the closing."""

    motion: MotionLimits
    fast_closing: bool = False  # one request to near the fruit, then single counts under force control
    # Settle after every move, or only where the next step needs the arm at rest: at the grasp (before closing), at
    # the place (before opening) and at home (before the next fruit's perception).
    settle_every_move: bool = True


def fast_schedule(cell: CellLimits) -> Schedule:
    """`+fast`: the cell's own motion limits, one closing request until near the fruit, and settles only where the
    next step needs the arm at rest."""
    motion = MotionLimits(cell.joint_speed_rad_s, cell.joint_accel_rad_s2, cell.tcp_speed_m_s, cell.tcp_accel_m_s2)
    return Schedule(motion, fast_closing=True, settle_every_move=False)


def fast_transport_acceleration_m_s2(
    hold_force_n: float,
    mass_kg: float,
    friction_coefficient: float,
    slip_margin: float,
    floor_m_s2: float,
    ceiling_m_s2: float = CELL_PRESETS[DEFAULT_CELL].tcp_accel_m_s2,
) -> float:
    """The largest transport acceleration at which a two-pad hold still keeps `slip_margin` over the Coulomb minimum
    (solving hold >= margin m (g + a) / (2 mu) for a); never below `floor_m_s2` (the envelope's a_max, which the
    set-point already clears) and never above `ceiling_m_s2`, the cell's TCP acceleration limit (its safety layer
    enforces it anyway)."""
    a = float(max_acceleration_at_margin_m_s2(hold_force_n, mass_kg, friction_coefficient, slip_margin))
    return float(min(max(a, floor_m_s2), max(ceiling_m_s2, floor_m_s2)))


@dataclass(frozen=True)
class Policy:
    """The base policy is `v2f`'s behaviour; each policy below overrides what it does differently."""

    name: str
    lower_bound_percentile: float | None = None  # replaces the envelope's when set (`:p<P>`)
    fast: bool = False  # `+fast`

    usage: ClassVar[str] = ""  # how the name is spelled (help and errors)
    model: ClassVar[str] = "proposed"  # which trained model predicts (every policy records the prediction)
    uses_envelope: ClassVar[bool] = True  # whether the envelope's assumptions (density, friction) enter its force
    needs_truth: ClassVar[bool] = False  # the twin's truth (FruitTruth): the sim backend only
    refines_in_hand: ClassVar[bool] = False
    probes: ClassVar[bool] = False  # the in-hand decision (`v2f-probe`)
    takes_percentile: ClassVar[bool] = True
    takes_argument: ClassVar[bool] = False  # `fixed:<N>`, `learned:<DIR>`

    @classmethod
    def parse(cls, argument: str, name: str, source: str) -> Policy:
        """The policy from the text after its base name (`fixed:` and `learned:` take one)."""
        return cls(name)

    @property
    def learned_dir(self) -> str | None:
        """A behaviour-cloning policy's directory: it moves the arm and the gripper (None: the scripted motions)."""
        return None

    def envelope_for(self, envelope: GraspEnvelopeConfig) -> GraspEnvelopeConfig:
        """The envelope this policy predicts and refines under."""
        if self.lower_bound_percentile is None:
            return envelope
        return replace(envelope, lower_bound_percentile=self.lower_bound_percentile)

    def check_model(self, model: object) -> None:
        """Refuse, before any device moves, a model this policy cannot run on."""

    def decide(self, predicted: SetPoint, envelope: GraspEnvelopeConfig, truth: FruitTruth | None) -> SetPoint:
        """The set-point this policy grips at, from the model's prediction (and the truth, for the oracle)."""
        return predicted

    def force_limit_n(self, setpoint: SetPoint, truth: FruitTruth | None) -> float:
        """Abort and open above this force while closing."""
        return setpoint.F_y_N

    def schedule(self, configured: Schedule, cell: CellLimits) -> Schedule:
        """The motions: the controller's configured ones, or the cell's limits with `+fast`."""
        return fast_schedule(cell) if self.fast else configured

    def slip_inputs(self, setpoint: SetPoint, envelope: GraspEnvelopeConfig, truth: FruitTruth | None):
        """(mass kg, friction coefficient) this policy judges slip with: the envelope's, from the camera's volume."""
        return setpoint.mass_g / 1000, envelope.friction_coefficient

    def transport_acceleration_m_s2(
        self,
        hold_force_n: float,
        setpoint: SetPoint,
        envelope: GraspEnvelopeConfig,
        truth: FruitTruth | None,
        cell: CellLimits,
    ) -> float:
        """The acceleration of the lift, transport and place: the envelope's a_max, or with `+fast` the largest the
        smaller of the hold force and F_set keeps the required slip margin at, within the cell's TCP limit."""
        if not self.fast:
            return envelope.max_acceleration_m_s2
        mass_kg, friction = self.slip_inputs(setpoint, envelope, truth)
        return fast_transport_acceleration_m_s2(
            min(hold_force_n, setpoint.F_set_N),
            mass_kg,
            friction,
            envelope.slip_margin_required,
            envelope.max_acceleration_m_s2,
            cell.tcp_accel_m_s2,
        )


POLICIES: dict[str, type[Policy]] = {}  # base name -> class, in the order of the module docstring


def register(base: str, usage: str | None = None):
    def add(cls: type[Policy]) -> type[Policy]:
        cls.usage = usage or base
        POLICIES[base] = cls
        return cls

    return add


@register("v2f")
class V2F(Policy):
    pass


@register("v2f-paper")
class V2FPaper(Policy):
    model: ClassVar[str] = "paper"

    def check_model(self, model: object) -> None:
        if isinstance(model, V2FProposed):  # recorded as v2f-paper, it would be the proposed model's result
            raise InputError(
                f"--policy {self.name}: needs the paper-faithful model (v2f train --kind paper); this is V2F (proposed)"
            )


@register("v2f-least")
class V2FLeast(Policy):
    def decide(self, predicted: SetPoint, envelope: GraspEnvelopeConfig, truth: FruitTruth | None) -> SetPoint:
        return least_force_setpoint(predicted, envelope, self.name) if predicted.feasible else predicted


class InHand(Policy):
    """A policy that reads what the proposed model alone calibrated for in-hand evidence (`needs`)."""

    needs: ClassVar[str] = ""

    def check_model(self, model: object) -> None:
        if not isinstance(model, V2FProposed):
            raise InputError(
                f"--policy {self.name}: {self.needs} needs V2F (proposed); this model is the paper-faithful one"
            )


@register("v2f-refine")
class V2FRefine(InHand):
    refines_in_hand: ClassVar[bool] = True
    needs: ClassVar[str] = "the in-hand refinement, which updates its stiffness spread,"


@register("v2f-probe")
class V2FProbe(InHand):
    probes: ClassVar[bool] = True
    needs: ClassVar[str] = "the in-hand decision, which reads its in-hand bound,"


@register("fixed", "fixed:<N>")
@dataclass(frozen=True)
class Fixed(Policy):
    force_n: float = 0.0
    uses_envelope: ClassVar[bool] = False
    takes_percentile: ClassVar[bool] = False
    takes_argument: ClassVar[bool] = True

    @classmethod
    def parse(cls, argument: str, name: str, source: str) -> Policy:
        try:
            force = float(argument)
        except ValueError:
            force = math.nan
        if not 0 < force < FORCE_RANGE_N[0]:
            raise InputError(f"{source}: {name!r}: fixed:<N> needs a force 0 < N < {FORCE_RANGE_N[0]:g} newtons")
        return cls(name, force_n=force)

    def decide(self, predicted: SetPoint, envelope: GraspEnvelopeConfig, truth: FruitTruth | None) -> SetPoint:
        return replace(
            predicted, F_set_N=self.force_n, feasible=True, reason=f"{self.name}: {self.force_n} N for every fruit"
        )

    def force_limit_n(self, setpoint: SetPoint, truth: FruitTruth | None) -> float:
        return FORCE_RANGE_N[0]  # a vision-blind gripper knows no yield force: the 2F-85's lowest FOR limit


@register("oracle")
class Oracle(Policy):
    uses_envelope: ClassVar[bool] = False
    needs_truth: ClassVar[bool] = True
    takes_percentile: ClassVar[bool] = False

    def decide(self, predicted: SetPoint, envelope: GraspEnvelopeConfig, truth: FruitTruth | None) -> SetPoint:
        if truth is None:
            raise InputError("--policy oracle: needs the twin's truth (the sim backend only)")
        f_set, reason = oracle_force_n(truth, envelope)
        return replace(predicted, F_set_N=f_set, feasible=f_set > 0, reason=reason)

    def force_limit_n(self, setpoint: SetPoint, truth: FruitTruth | None) -> float:
        return truth.bioyield_force_n if truth is not None else setpoint.F_y_N

    def slip_inputs(self, setpoint: SetPoint, envelope: GraspEnvelopeConfig, truth: FruitTruth | None):
        return truth.mass_kg, truth.friction_coefficient  # decide() has refused a missing truth


@register("learned", "learned:<DIR>")
@dataclass(frozen=True)
class Learned(Policy):
    directory: str = ""
    takes_percentile: ClassVar[bool] = False
    takes_argument: ClassVar[bool] = True

    @classmethod
    def parse(cls, argument: str, name: str, source: str) -> Policy:
        if not (Path(argument) / "metadata.json").is_file():
            raise InputError(f"{source}: {name!r}: {argument!r} is not a learned policy's directory (v2f train-bc)")
        return cls(name, directory=argument)

    @property
    def learned_dir(self) -> str | None:
        return self.directory


MODEL_POLICIES = tuple(base for base, cls in POLICIES.items() if cls.takes_percentile)
MODELS = tuple(dict.fromkeys(cls.model for cls in POLICIES.values()))  # the trained models a policy can start from


def policy_names(also: tuple[str, ...] = ()) -> str:
    """Every policy's spelling, then `also`, for help and errors."""
    names = (f"{cls.usage}[:p<P>]" if cls.takes_percentile else cls.usage for cls in POLICIES.values())
    return f"{', '.join((*names, *also))} (a policy may end in {FAST})"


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


def _unknown(name: str, source: str, also: tuple[str, ...]) -> InputError:
    return InputError(f"{source}: unknown policy {name!r}; expected one of {policy_names(also)}")


def resolve_policy(name: str, source: str = "--policy", also: tuple[str, ...] = ()) -> Policy:
    """The policy called `name`; `also` lists names the caller accepts besides these (for the error message)."""
    head, fast = (name.removesuffix(FAST), True) if name.endswith(FAST) else (name, False)
    base, marker, argument = head.partition(":")
    cls = POLICIES.get(base)
    if cls is None or ("+" in head and cls is not Learned):
        raise _unknown(name, source, also)
    if cls.takes_percentile and marker:
        low, high = LIMITS["lower_bound_percentile"]
        percentile = argument.removeprefix("p")
        p = float(percentile) if argument.startswith("p") and re.fullmatch(r"\d+(\.\d+)?", percentile) else math.nan
        if not low < p <= high:
            raise InputError(f"{source}: {name!r}: :p<P> needs a percentile {low:g} < P <= {high:g}")
        return replace(cls(name), lower_bound_percentile=p, fast=fast)
    if bool(marker) != cls.takes_argument:
        raise _unknown(name, source, also)
    return replace(cls.parse(argument, name, source), fast=fast)
