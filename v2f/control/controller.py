"""The V2F grasp controller. It sees only the `Robot` protocols, so the same code drives the twin and the hardware.

perceive (stereo frame -> vision -> features) -> predict (V2F model -> F_set, or refuse) -> approach (IK to a
pre-grasp pose along the fruit's length, pinch across its width) -> close one POS count at a time until the load cell
reads F_set (bounded overshoot, timeout, hard force limit) -> lift and transport at a_max -> place, release,
retreat and home (ready for the next fruit) -> re-scan. The policy sets the force, the closing's limit, the motions'
speeds and the transport's acceleration (`v2f.control.policy`).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from v2f.control import CYCLE_PHASES, DEFAULT_POLICY
from v2f.control.motion import move_joints, move_linear
from v2f.control.policy import FruitTruth, MotionLimits, Policy, Schedule, resolve_policy
from v2f.control.refine import Refinement, fit_stiffness, refine_bioyield
from v2f.errors import DeviceUnreachable, InputError
from v2f.model.conformal import LOWER_BOUND_PERCENTILE
from v2f.model.eps_prior import prior_eps_y
from v2f.model.features import fruit_row
from v2f.model.setpoint import GraspEnvelopeConfig, SetPoint, compute_setpoint, stress_force_n
from v2f.physics.hertz import effective_modulus_pa
from v2f.robot.command import GripperRequest
from v2f.robot.faults import Abort, DeviceFault
from v2f.robot.grasp import APPROACH_OFFSET_M, approach_poses, side_grasp_pose
from v2f.robot.gripper_2f85 import OBJ_AT_TARGET, POS_CLOSED, TOOL_OFFSET_M, pos_of_width
from v2f.robot.interfaces import Robot, StereoImage
from v2f.robot.pads import episode_pads, pad_rig
from v2f.robot.ur10e import HOME_Q, solve_ik
from v2f.schema import MAYBE_NUMBER, mapping, number, of_dataclass, one_of
from v2f.vision.config import VisionConfig
from v2f.vision.measure import Measurement
from v2f.vision.pipeline import Detection, measure_frame
from v2f.vision.segment import Segmenter


@dataclass(frozen=True)
class ControllerConfig(MotionLimits):
    home_q: tuple[float, ...] = tuple(HOME_Q.tolist())
    place_offset_m: tuple[float, float, float] = (0.0, 0.10, 0.0)  # place = pick + this (the place stand)
    approach_offset_m: float = APPROACH_OFFSET_M  # pre-grasp distance back along the approach axis
    lift_m: float = 0.03
    open_clearance_m: float = 0.012  # open to Y0 + this before the approach
    close_settle_s: float = 0.08  # wait after each POS count before reading the load cell
    close_timeout_s: float = 20.0
    hard_force_limit_n: float = 0.0  # abort and open above this; 0: the predicted yield force F_y
    contact_force_n: float = 0.02  # first touch
    near_gap_m: float = 0.002  # single counts once the pads are this close to the measured width
    rescan_delay_s: float = 1.0
    force_override_n: float = 0.0  # experiments only: grip at this force, bypassing the envelope (0: off)
    # The pads (`v2f.robot.pads`): "foam", "acrylic" or a layer stiffness in N/m; empty: the scene's, or the default
    # rig on a real cell (`episode_pads`). In-hand refinement subtracts the layer's compression from the closing.
    pads: str = ""

    def __post_init__(self) -> None:
        super().__post_init__()  # the motion limits
        if not self.close_settle_s > 0:
            raise InputError("controller: speeds, accelerations and the settle time must be positive")
        if self.pads:
            pad_rig(self.pads, "controller.pads")

    @property
    def schedule(self) -> Schedule:
        return Schedule(MotionLimits.of(self))


@dataclass
class EpisodeLog:
    """What the controller did and saw, with the reason of any abort."""

    phase_times_s: dict[str, float] = field(default_factory=dict)
    events: list[str] = field(default_factory=list)
    force_trace: list[tuple[float, int, float]] = field(default_factory=list)  # (t, POS, force) while closing
    measurement: Measurement | None = None
    rescan: Measurement | None = None
    setpoint: SetPoint | None = None
    policy: str = DEFAULT_POLICY
    refinement: Refinement | None = None  # v2f-refine, v2f-probe: the last in-hand update of F_y
    probed: bool = False  # v2f-probe: vision refused the fruit for its envelope, and the closing probed it
    hold_force_n: float = 0.0
    peak_force_n: float = 0.0
    transport_accel_m_s2: float | None = None  # what the lift, transport and place used (the slip checks read it)
    # "placed", "refused", "released" (refused in hand), "set aside" (in hand, outside the in-hand calibration),
    # "aborted", "lost" (released, then not found by the re-scan)
    outcome: str = "not run"
    reason: str = ""
    grasp_pose: list[list[float]] | None = None
    contour: list[list[float]] | None = None
    rescan_contour: list[list[float]] | None = None
    wall_times_s: dict[str, float] = field(default_factory=dict)  # perf_counter at each phase (benchmarks)
    images: dict[str, np.ndarray] = field(default_factory=dict, repr=False)  # camera frames, not serialised

    @property
    def phase_durations_s(self) -> dict[str, float]:
        """Seconds per phase of the cycle (`CYCLE_PHASES`), each from its mark to the next one reached; a phase the
        episode never reached is left out, and an abort's last phase ends at the abort's end."""
        marks = [(p, self.phase_times_s[p]) for p in (*CYCLE_PHASES, "ready") if p in self.phase_times_s]
        if "ready" not in self.phase_times_s and "end" in self.phase_times_s:
            marks.append(("end", self.phase_times_s["end"]))
        return {name: later - t for (name, t), (_, later) in itertools.pairwise(marks) if name in CYCLE_PHASES}

    @property
    def cycle_time_s(self) -> float | None:
        """Simulated (or cell) seconds from perceive until the arm is home, ready for the next fruit (to the abort's
        end when it never got there)."""
        start = self.phase_times_s.get("perceive")
        ready = self.phase_times_s.get("ready", self.phase_times_s.get("end"))
        return None if start is None or ready is None else ready - start

    def to_json(self) -> dict:
        data = asdict(self)
        del data["images"]
        data["cycle_time_s"] = self.cycle_time_s
        data["phase_durations_s"] = self.phase_durations_s
        data["measurement"] = self.measurement.to_json() if self.measurement else None
        data["rescan"] = self.rescan.to_json() if self.rescan else None
        data["setpoint"] = self.setpoint.to_json() if self.setpoint else None
        data["refinement"] = self.refinement.to_json() if self.refinement else None
        return data


# What `EpisodeLog.to_json` writes (result.json's "log"): its fields by their annotations, the frames left out.
LOG_SCHEMA = of_dataclass(EpisodeLog, exclude=("images",)) | {
    "cycle_time_s": MAYBE_NUMBER,
    "phase_durations_s": mapping(one_of(*CYCLE_PHASES), number()),
}

PAD_PASS_CLEARANCE_M = 0.02  # the pads' half length along the approach (11 mm) and a margin
FAST_CLOSING_GAP_M = 0.006  # the fast schedule's one request stops at the measured width + this
UNTOUCHED_SETTLE_S = 0.03  # before the pads touch, a count changes no force that must settle


class InHandRefusal(Abort):
    """The closing curve's evidence leaves no safe force: release the fruit."""


class SetAside(InHandRefusal):
    """The in-hand stiffness lies outside what the in-hand bound was calibrated on: no bound is trusted."""


def grasp_pose(measurement: Measurement) -> np.ndarray:
    """TCP pose at the fruit's centre: approach along its length axis (pointing away from the base), pads across
    its width, in the workcell frame."""
    yaw = math.radians(measurement.orientation_deg)
    return side_grasp_pose(np.asarray(measurement.centre_m, float), np.array([math.cos(yaw), math.sin(yaw), 0.0]))


def measure_fruit(frame: StereoImage, vision: VisionConfig, segmenter: Segmenter) -> Detection:
    """The one fruit in a stereo frame, measured (raises InputError when there is none to measure)."""
    (detection, *_) = measure_frame(frame.left, frame.depth, frame.intrinsics, vision, segmenter, source="camera")
    return detection


def grasp_setpoint(
    policy: Policy,
    model,
    envelope: GraspEnvelopeConfig,
    eps_y_prior: dict,
    m: Measurement,
    cultivar: str,
    hydration: str,
    truth: FruitTruth | None,
) -> SetPoint:
    """The set-point `policy` grips a measured fruit at: the model's prediction from the camera's sizes, under the
    policy's envelope, then the policy's decision. The controller and the learning environment's rollouts both
    call this."""
    row = fruit_row(
        cultivar, hydration, m.Y0_cm, m.Z0_cm, m.A0_cm2, m.V0_cm3, prior_eps_y(eps_y_prior, cultivar, hydration)
    )
    predicted = compute_setpoint(model, row, envelope, eps_y_from_prior=True)
    return policy.decide(predicted, envelope, truth)


def place_position_m(grasp_pose, place_offset_m) -> np.ndarray:
    """Where the controller puts the fruit down: the grasp's centre moved by the place offset (workcell, m)."""
    return np.asarray(grasp_pose)[:3, 3] + np.asarray(place_offset_m)


def _shifted(pose: np.ndarray, offset: np.ndarray) -> np.ndarray:
    moved = pose.copy()
    moved[:3, 3] = pose[:3, 3] + offset
    return moved


class GraspController:
    def __init__(
        self,
        robot: Robot,
        model,
        segmenter: Segmenter,
        vision: VisionConfig,
        envelope: GraspEnvelopeConfig,
        config: ControllerConfig,
        eps_y_prior: dict,
        policy: Policy | None = None,
        truth: FruitTruth | None = None,
    ) -> None:
        """`truth` is the oracle's alone; every other policy sees only the devices."""
        self.robot, self.model, self.segmenter = robot, model, segmenter
        self.policy = policy or resolve_policy(DEFAULT_POLICY)
        self.policy.check_model(model)
        self.vision, self.envelope, self.config = vision, self.policy.envelope_for(envelope), config
        self.eps_y_prior = eps_y_prior
        self.truth = truth
        self.schedule = self.policy.schedule(config.schedule)
        self.pads = pad_rig(episode_pads(config.pads), "controller.pads")
        self.log = EpisodeLog(policy=self.policy.name)
        # Run once connected, before the tare; returns what it found, raises DeviceFault (the cell's pad weighing).
        self.connect_check: Callable[[], str] | None = None

    # --- helpers ------------------------------------------------------------------------------------------------

    def _mark(self, phase: str) -> None:
        self.log.phase_times_s[phase] = self.robot.clock.now()
        self.log.wall_times_s[phase] = time.perf_counter()

    def _event(self, text: str) -> None:
        self.log.events.append(f"{self.robot.clock.now():8.3f} s  {text}")

    def _grip(self, position: int, speed: int, seconds: float) -> None:
        """Request POS `position` (FOR 0), then let `seconds` pass with the arm held."""
        robot = self.robot
        robot.send_action(robot.hold(GripperRequest(position, speed, 0)))
        robot.wait(seconds - robot.arm.period_s)

    def _grip_until_there(self, position: int, speed: int, deadline_s: float, poll_s: float) -> None:
        """Request POS `position`, then wait until the gripper reports it reached it (or the deadline passes)."""
        robot = self.robot
        self._grip(position, speed, 0.02)
        while robot.gripper.observe().object_status != OBJ_AT_TARGET and robot.clock.now() < deadline_s:
            robot.wait(poll_s)

    def _open(self, width_m: float) -> None:
        self._grip_until_there(int(np.floor(pos_of_width(width_m))), 255, self.robot.clock.now() + 2.0, 0.02)

    def _safe_stop(self, reason: str) -> None:
        self.log.outcome, self.log.reason = "aborted", reason
        self._event(f"abort: {reason}")
        # Best effort: a device that failed may fail again here; that must not hide the first reason.
        for action, step in (("stop the arm", self.robot.stop), ("open", lambda: self._open(self.open_width))):
            try:
                step()
            except Exception as exc:  # any device error: the abort is already recorded
                self._event(f"safe stop: could not {action}: {exc}")

    def _move_joints_to(self, pose: np.ndarray, what: str, stop: bool = True) -> None:
        """A joint move to the IK solution for `pose` nearest the home pose (`stop`: see `move_joints`)."""
        c = self.config
        try:
            q = solve_ik(pose, np.asarray(c.home_q, float), tool_offset_m=TOOL_OFFSET_M)
        except ValueError:
            raise Abort(f"{what}: the joint move's pose is out of reach") from None
        stop = stop or self.schedule.settle_every_move
        if not move_joints(
            self.robot, q, self.schedule.motion.joint_speed_rad_s, self.schedule.motion.joint_accel_rad_s2, stop
        ):
            raise Abort(f"{what}: the joint move did not settle")

    def _move_linear(
        self, pose: np.ndarray, accel: float, what: str, stop: bool = True, speed: float | None = None
    ) -> None:
        stop = stop or self.schedule.settle_every_move
        if not move_linear(self.robot, pose, speed or self.schedule.motion.linear_speed_m_s, accel, stop):
            raise Abort(f"{what}: the arm could not follow the line (no IK or not settled)")

    # --- phases -------------------------------------------------------------------------------------------------

    def perceive(self) -> Measurement:
        self._mark("perceive")
        frame = self.robot.camera.observe()
        self.log.images["perceive"] = frame.left
        try:
            detection = measure_fruit(frame, self.vision, self.segmenter)
        except InputError as exc:
            raise Abort(f"perception: {exc}") from None
        self.log.contour = detection.contour.tolist()
        self.log.images["perceive_mask"] = detection.mask
        self._event(
            f"measured Y0 {detection.measurement.Y0_cm:.3f} cm, Z0 {detection.measurement.Z0_cm:.3f} cm, "
            f"A0 {detection.measurement.A0_cm2:.3f} cm2"
        )
        return detection.measurement

    def predict(self, m: Measurement, cultivar: str, hydration: str) -> SetPoint:
        self._mark("predict")
        setpoint = grasp_setpoint(
            self.policy, self.model, self.envelope, self.eps_y_prior, m, cultivar, hydration, self.truth
        )
        if self.config.force_override_n > 0:
            setpoint = replace(
                setpoint,
                F_set_N=self.config.force_override_n,
                feasible=True,
                reason=f"override: F_set {self.config.force_override_n} N, envelope bypassed",
            )
        self._event(f"F_set {setpoint.F_set_N:.3f} N, F_slip {setpoint.F_slip_N:.3f} N, F_y {setpoint.F_y_N:.3f} N")
        return setpoint

    def approach(self, target: np.ndarray) -> None:
        self._mark("approach")
        c = self.config
        above, pre = approach_poses(target, c.approach_offset_m)
        self._open(self.open_width)
        self._move_joints_to(above, "approach to the pre-grasp pose", stop=False)
        self._move_linear(pre, self.schedule.motion.free_accel_m_s2, "approach", stop=False)
        if self.schedule.motion.linear_speed_m_s > c.linear_speed_m_s:
            # Fast to where the pads' leading edges reach the fruit's end; the rest, where the open pads pass the
            # fruit with a few millimetres to spare, at the configured speed (faster, the arm's tracking error pushed
            # soft fruits off the stand in the twin).
            reach = min(self.log.measurement.Z0_cm / 200 + PAD_PASS_CLEARANCE_M, c.approach_offset_m)
            self._move_linear(
                _shifted(target, -reach * target[:3, 2]), self.schedule.motion.free_accel_m_s2, "approach"
            )
        self._move_linear(target, c.free_accel_m_s2, "approach", speed=c.linear_speed_m_s)

    def close(self, setpoint: SetPoint) -> None:
        """One count at a time until the load cell reads F_set; stop half an increment early (bounded overshoot) but
        never below the envelope's floor."""
        self._mark("close")
        c = self.config
        cell, clock = self.robot.load_cell, self.robot.clock
        limit = c.hard_force_limit_n or self.policy.force_limit_n(setpoint, self.truth)
        target = setpoint.F_set_N
        # Never hold below the envelope's floor: stopping half an increment early would, on a stiff fruit gripped
        # at its floor (v2f-least), leave it below the slip margin.
        enveloped = self.policy.uses_envelope and self.config.force_override_n <= 0
        floor = self.envelope.slip_floor_n(setpoint.F_slip_N) if enveloped else 0.0
        touched: list[tuple[int, float]] = []  # (POS, force) in contact: the refinement's evidence
        # A fruit vision refused for its envelope is probed: closed to the probe's ceiling, then decided in hand.
        probing = self.policy.probes and not setpoint.feasible
        if probing:
            self.log.probed = True
            target = self._probe_ceiling_n(setpoint)
            self._event(f"probe: vision refused; touching up to {target:.3f} N")
        pos = int(np.floor(pos_of_width(self.open_width)))
        near = pos_of_width(self.log.measurement.Y0_cm / 100 + c.near_gap_m)  # fine steps from here on
        deadline = clock.now() + c.close_timeout_s
        early = int(np.floor(pos_of_width(self.log.measurement.Y0_cm / 100 + FAST_CLOSING_GAP_M)))
        if self.schedule.fast_closing and pos < early:
            # One request to near the fruit at the closing's own speed (SPE 0): at full speed the pads' momentum
            # reads as force on the load cells and carries the fingers into a soft fruit.
            pos = early
            self._grip_until_there(pos, 0, deadline, 0.01)
        last, increment = 0.0, 0.0
        while True:
            touching = last > c.contact_force_n
            fine = touching or pos >= near
            pos += 1 if fine else 2
            if pos > POS_CLOSED or clock.now() > deadline:
                raise Abort(f"close: force {last:.3f} N not reached {setpoint.F_set_N:.3f} N at full close or timeout")
            # Untouched, a count changes no force to settle: the fast schedule reads the cell at once.
            loaded = touching if self.schedule.fast_closing else fine
            settle = c.close_settle_s if loaded else UNTOUCHED_SETTLE_S
            self._grip(pos, 0, settle)
            force = cell.observe().force_n
            if not loaded and force > c.contact_force_n:
                # The count that touches is read settled, as every loaded count is: read early, the pads' layer
                # still lags, and the closing would step one count past a small set-point.
                self.robot.wait(c.close_settle_s - settle)
                force = cell.observe().force_n
            self.log.force_trace.append((clock.now(), pos, force))
            if force > limit:
                raise Abort(f"over-force: load cell {force:.3f} N above the limit {limit:.3f} N")
            if force > c.contact_force_n:
                # From the first touch on: the count that touched added at least what it reads.
                increment = max(force - last, 0.0)
            last = force
            # In hand, only on the envelope's own set-point: an override (an experiment) grips at what it says.
            if (self.policy.refines_in_hand or self.policy.probes) and enveloped and force > c.contact_force_n:
                touched.append((pos, force))
                if self.policy.refines_in_hand:
                    target = self._refined_target(setpoint, touched, target)
                elif not probing:
                    target, limit = self._in_hand_target(setpoint, touched, target, limit, decide=False)
            if probing and force + 0.5 * increment >= target:
                probing = False  # the probe is done: from here the closing grips, or the fruit is let go
                target, limit = self._in_hand_target(setpoint, touched, target, limit, decide=True)
                self.log.setpoint = replace(
                    setpoint,
                    F_set_N=target,
                    feasible=True,
                    slip_margin=target / setpoint.F_slip_N,
                    bioyield_margin=setpoint.F_y_N / target,
                    reason=f"in-hand: {self.envelope.safety_factor:g} x the in-hand lower-bound F_y",
                )
                self._event(f"probe: gripping at {target:.3f} N")
            elif not probing and force + 0.5 * increment >= target and force >= floor:
                break
        self.log.hold_force_n = last
        self.log.transport_accel_m_s2 = self.policy.transport_acceleration_m_s2(
            last, setpoint, self.envelope, self.truth
        )
        self._event(
            f"holding at POS {pos}: {last:.3f} N (target {target:.3f} N, set-point {setpoint.F_set_N:.3f} N); "
            f"transport at {self.log.transport_accel_m_s2:.2f} m/s2"
        )

    def _probe_ceiling_n(self, setpoint: SetPoint) -> float:
        """Where the probe stops: below the Coulomb minimum (the pads never hold the fruit) and below the safety
        factor x the camera's 95 % lower-bound F_y, whatever the policy's percentile: a fruit refused at the 20th
        percentile may yield below its Coulomb minimum, and a probe up to that pressed two such Sagai past bioyield."""
        percentile = min(LOWER_BOUND_PERCENTILE, self.envelope.lower_bound_percentile)
        log_hat = np.array([math.log(setpoint.sigma_hat_kPa)])
        cautious_kpa = float(self.model.conformal_prior_eps_.lower_bound(log_hat, percentile)[0])
        cautious_n = float(stress_force_n(cautious_kpa, setpoint.area_cm2))
        return min(setpoint.F_slip_N, setpoint.F_set_N, self.envelope.safety_factor * cautious_n)

    def _in_hand_target(
        self, setpoint: SetPoint, touched: list[tuple[int, float]], target: float, limit: float, decide: bool
    ) -> tuple[float, float]:
        """(target force, force limit) after the touching counts so far, from the in-hand bound (`v2f.model.in_hand`):
        never above the bound's safety factor x lower F_y, nor the limit above its median. Releases the fruit when
        no force above the slip floor is left, sets it aside when its stiffness lies outside the calibration; with
        `decide` (the probe's end) the target may rise to the bound's, and too few counts to fit release the fruit."""
        m, floor = self.log.measurement, self.envelope.slip_floor_n(setpoint.F_slip_N)
        pos, force = np.array(touched, float).T
        fit = fit_stiffness(pos, force, m.Y0_cm / 100, m.Z0_cm / 100, self.pads.compliance_m_n)
        if fit is None:
            if decide:
                raise InHandRefusal(
                    f"in-hand probe: {len(touched)} touching counts up to {target:.3f} N are too few to fit a stiffness"
                )
            return target, limit
        bound = self.model.in_hand_
        e_star_hat = float(effective_modulus_pa(setpoint.E_kPa * 1e3, setpoint.nu))
        delta = math.log(fit.e_star_pa / e_star_hat)
        if not bound.covers(delta, fit.rel_se):
            raise SetAside(
                f"in-hand probe: stiffness {fit.e_star_pa / 1e3:.1f} kPa (log se {fit.rel_se:.2f}) is "
                f"exp({delta:+.2f}) x the model's, outside "
                f"the calibrated exp({bound.delta_range[0]:+.2f})..exp({bound.delta_range[1]:+.2f})"
            )
        lower_kpa = bound.lower_bound_kpa(
            math.log(setpoint.sigma_hat_kPa), delta, fit.rel_se, self.envelope.lower_bound_percentile
        )
        median = setpoint.F_y_N * math.exp(bound.slope * delta)
        lower = float(stress_force_n(lower_kpa, setpoint.area_cm2))
        self.log.refinement = Refinement(e_star_hat, fit.e_star_pa, setpoint.F_y_N, median, median, lower, fit.n_points)
        allowed = self.envelope.safety_factor * lower
        if allowed < floor:
            raise InHandRefusal(
                f"in-hand bound: F_y lower bound {lower:.3f} N leaves no force above "
                f"{self.envelope.slip_margin_required} x the Coulomb minimum {setpoint.F_slip_N:.3f} N"
            )
        return (allowed if decide else min(target, allowed)), min(limit, max(median, allowed))

    def _refined_target(self, setpoint: SetPoint, touched: list[tuple[int, float]], target: float) -> float:
        """Lower the target force when the posterior's lower bound says so; release when no safe force is left."""
        m = self.log.measurement
        pos, force = np.array(touched, float).T
        fit = fit_stiffness(pos, force, m.Y0_cm / 100, m.Z0_cm / 100, self.pads.compliance_m_n)
        if fit is None:
            return target
        r = refine_bioyield(
            fit,
            setpoint.E_kPa * 1e3,
            setpoint.nu,
            setpoint.F_y_N,
            stress_force_n(setpoint.sigma_interval_kPa[0], setpoint.area_cm2),
            setpoint.E_star_log_sd,
            setpoint.F_y_E_star_slope,
            self.envelope.lower_bound_percentile,
        )
        self.log.refinement = r
        refined = min(target, self.envelope.safety_factor * r.F_y_lower_N)
        if refined < self.envelope.slip_floor_n(setpoint.F_slip_N):
            raise InHandRefusal(
                f"in-hand refinement: F_y lower bound {r.F_y_lower_N:.3f} N leaves no force above "
                f"{self.envelope.slip_margin_required} x the Coulomb minimum {setpoint.F_slip_N:.3f} N"
            )
        if refined < target:
            self._event(f"refined: F_y {r.F_y_posterior_N:.3f} N (lower {r.F_y_lower_N:.3f} N), target {refined:.3f} N")
        return refined

    def transport_and_place(self, target: np.ndarray) -> None:
        c = self.config
        a_max = self.log.transport_accel_m_s2
        self._mark("lift")
        lifted = _shifted(target, np.array([0.0, 0.0, c.lift_m]))
        self._move_linear(lifted, a_max, "lift", stop=False)
        self._mark("transport")
        place = _shifted(target, np.asarray(c.place_offset_m, float))
        self._move_linear(_shifted(place, np.array([0.0, 0.0, c.lift_m])), a_max, "transport", stop=False)
        self._mark("place")
        self._move_linear(_shifted(place, np.array([0.0, 0.0, 0.001])), a_max, "place")
        self._mark("release")
        self._open(self.open_width)
        self._mark("retreat")
        retreat = _shifted(place, -c.approach_offset_m * place[:3, 2])
        self._move_linear(retreat, self.schedule.motion.free_accel_m_s2, "retreat", stop=False)
        self._mark("home")
        move_joints(
            self.robot,
            np.asarray(c.home_q, float),
            self.schedule.motion.joint_speed_rad_s,
            self.schedule.motion.joint_accel_rad_s2,
        )
        self._mark("ready")

    def rescan(self) -> None:
        self.robot.wait(self.config.rescan_delay_s)
        self._mark("rescan")
        frame = self.robot.camera.observe()
        self.log.images["rescan"] = frame.left
        try:
            detections = measure_frame(
                frame.left,
                frame.depth,
                frame.intrinsics,
                replace(self.vision, multiple="measure"),
                self.segmenter,
                source="re-scan",
            )
        except InputError as exc:  # nothing the user gave: the fruit is out of view, off the table or fallen
            self.log.outcome, self.log.reason = "lost", f"the re-scan found no fruit ({exc})"
            self._event(f"re-scan: {exc}: the fruit is lost")
            return
        # The placed fruit is the detection nearest the place position.
        place = place_position_m(self.log.grasp_pose, self.config.place_offset_m)
        nearest = min(detections, key=lambda d: math.dist(d.measurement.centre_m, place))
        self.log.rescan = nearest.measurement
        self.log.rescan_contour = nearest.contour.tolist()

    # --- the episode ---------------------------------------------------------------------------------------------

    def manipulate(self, target: np.ndarray, setpoint: SetPoint) -> None:
        """From the open gripper at home to the fruit placed and the arm home again (raises Abort)."""
        self.approach(target)
        self.close(setpoint)
        self.transport_and_place(target)

    def run(self, cultivar: str, hydration: str) -> EpisodeLog:
        robot = self.robot
        self.open_width = 0.085
        try:
            robot.connect()
            if self.connect_check is not None:
                self._event(self.connect_check())
            robot.load_cell.tare()
        except (Abort, DeviceFault) as exc:  # no episode began: a device fault, not an aborted grasp
            raise DeviceUnreachable(str(exc)) from None
        try:
            m = self.perceive()
            self.log.measurement = m
            self.open_width = m.Y0_cm / 100 + self.config.open_clearance_m
            setpoint = self.predict(m, cultivar, hydration)
            self.log.setpoint = setpoint
            # A fruit vision refused for its envelope alone (F_set > 0) is the in-hand decision's to make.
            if not setpoint.feasible and not (self.policy.probes and setpoint.F_set_N > 0):
                self.log.outcome, self.log.reason = "refused", setpoint.reason
                self._event(f"refused: {setpoint.reason}")
                self._mark("ready")  # the arm never left home
                return self.log
            target = grasp_pose(m)
            self.log.grasp_pose = target.tolist()
            self.manipulate(target, setpoint)
            self.log.outcome = "placed"
            self.rescan()
        except Abort as exc:
            self._safe_stop(str(exc))
            if isinstance(exc, InHandRefusal):
                self.log.outcome = "set aside" if isinstance(exc, SetAside) else "released"
        self._mark("end")
        self.log.peak_force_n = max((f for _, _, f in self.log.force_trace), default=0.0)
        return self.log
