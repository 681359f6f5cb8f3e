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
from v2f.control.motion import move_joints, move_linear, tool_pose
from v2f.control.policy import FruitTruth, MotionLimits, Policy, Schedule, resolve_policy
from v2f.control.refine import MIN_POINTS, Refinement, fit_stiffness, refine_bioyield
from v2f.errors import DeviceUnreachable, InputError
from v2f.model.conformal import LOWER_BOUND_PERCENTILE
from v2f.model.eps_prior import prior_eps_y
from v2f.model.features import fruit_row
from v2f.model.setpoint import GraspEnvelopeConfig, SetPoint, compute_setpoint, stress_force_n
from v2f.physics.geometry import pinch_radii_m
from v2f.physics.hertz import effective_modulus_pa, two_plate_deformation_m
from v2f.robot.command import GripperRequest
from v2f.robot.faults import Abort, DeviceFault
from v2f.robot.grasp import APPROACH_OFFSET_M, approach_poses, side_grasp_pose
from v2f.robot.gripper_2f85 import OBJ_AT_TARGET, POS_CLOSED, STROKE_PER_COUNT_M, TOOL_OFFSET_M, pos_of_width
from v2f.robot.interfaces import Robot, StereoImage
from v2f.robot.pads import episode_pads, pad_rig
from v2f.robot.ur10e import CELL_PRESETS, DEFAULT_CELL, HOME_Q, CellLimits, solve_ik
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
    # The cell's motion limits (`CELL_PRESETS`): what `+fast` moves at, and the TCP speed every joint move keeps
    # under. "collaborative" (0.25 m/s, 1 rad/s) or "fenced" (the UR10e's own limits, less a 20 % margin).
    cell: str = DEFAULT_CELL

    def __post_init__(self) -> None:
        super().__post_init__()  # the motion limits
        if not self.close_settle_s > 0:
            raise InputError("controller: speeds, accelerations and the settle time must be positive")
        if self.pads:
            pad_rig(self.pads, "controller.pads")
        if self.cell not in CELL_PRESETS:
            raise InputError(
                f"controller.cell: {self.cell!r} is not a cell preset; expected one of {list(CELL_PRESETS)}"
            )

    @property
    def cell_limits(self) -> CellLimits:
        return CELL_PRESETS[self.cell]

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
FAST_CLOSING_SPE = 64  # that request's speed: ~52 mm/s, a quarter of the way from the 2F-85's slowest to its fastest
UNTOUCHED_SETTLE_S = 0.03  # before the pads touch, a count changes no force that must settle
OPEN_TIMEOUT_S = 2.0  # the 2F-85 opens fully in under a second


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
        self.schedule = self.policy.schedule(config.schedule, config.cell_limits)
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
        self._grip(position, speed, 0.02)
        self._wait_for_gripper(deadline_s, poll_s)

    def _wait_for_gripper(self, deadline_s: float, poll_s: float = 0.02) -> None:
        robot = self.robot
        while robot.gripper.observe().object_status != OBJ_AT_TARGET and robot.clock.now() < deadline_s:
            robot.wait(poll_s)

    @property
    def _open_position(self) -> int:
        return int(np.floor(pos_of_width(self.open_width)))

    @property
    def _pad_pass_m(self) -> float:
        """How far along the approach axis the open pads overlap the fruit: from its end to its centre, plus the pads'
        half length and a margin (never more than the approach offset)."""
        return min(self.log.measurement.Z0_cm / 200 + PAD_PASS_CLEARANCE_M, self.config.approach_offset_m)

    def _open(self) -> None:
        self._grip_until_there(self._open_position, 255, self.robot.clock.now() + OPEN_TIMEOUT_S, 0.02)

    def _safe_stop(self, reason: str) -> None:
        self.log.outcome, self.log.reason = "aborted", reason
        self._event(f"abort: {reason}")
        # Best effort: a device that failed may fail again here; that must not hide the first reason.
        for action, step in (("stop the arm", self.robot.stop), ("open", self._open)):
            try:
                step()
            except Exception as exc:  # any device error: the abort is already recorded
                self._event(f"safe stop: could not {action}: {exc}")

    def _move_joints_to(self, pose: np.ndarray, what: str, stop: bool = True) -> None:
        """A joint move to the IK solution for `pose` nearest the home pose, the TCP under the cell's speed limit
        (`stop`: see `move_joints`)."""
        c, motion = self.config, self.schedule.motion
        try:
            q = solve_ik(pose, np.asarray(c.home_q, float), tool_offset_m=TOOL_OFFSET_M)
        except ValueError:
            raise Abort(f"{what}: the joint move's pose is out of reach") from None
        stop = stop or self.schedule.settle_every_move
        tcp_limit = c.cell_limits.tcp_speed_m_s
        if not move_joints(self.robot, q, motion.joint_speed_rad_s, motion.joint_accel_rad_s2, stop, tcp_limit):
            raise Abort(f"{what}: the joint move did not settle")

    def _move_linear(
        self,
        pose: np.ndarray,
        accel: float,
        what: str,
        stop: bool = True,
        speed: float | None = None,
        slow_from: tuple[float, float] | None = None,
    ) -> None:
        stop = stop or self.schedule.settle_every_move
        speed = speed or self.schedule.motion.linear_speed_m_s
        joint_speed = self.schedule.motion.joint_speed_rad_s
        if not move_linear(self.robot, pose, speed, accel, stop, slow_from, joint_speed):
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
        c, motion = self.config, self.schedule.motion
        above, pre = approach_poses(target, c.approach_offset_m)
        if self.schedule.settle_every_move:
            self._open()
            self._move_joints_to(above, "approach to the pre-grasp pose")
            self._move_linear(pre, motion.free_accel_m_s2, "approach")
            self._move_linear(target, c.free_accel_m_s2, "approach", speed=c.linear_speed_m_s)
            return
        # The gripper opens to the fruit's width while the arm goes straight from home to the pre-grasp pose (the
        # shortest path at the cell's TCP speed limit; from home it comes from behind and above the fruit). Then one
        # line in: fast to where the pads' leading edges reach the fruit's end, the rest (the open pads pass the
        # fruit with a few millimetres to spare) at the configured speed (faster, the arm's tracking error pushed
        # soft fruits off the stand in the twin).
        deadline = self.robot.clock.now() + OPEN_TIMEOUT_S
        self.robot.send_action(self.robot.hold(GripperRequest(self._open_position, 255, 0)))
        self._move_linear(pre, motion.free_accel_m_s2, "approach to the pre-grasp pose", stop=False)
        self._wait_for_gripper(deadline)
        self._move_linear(target, motion.free_accel_m_s2, "approach", slow_from=(self._pad_pass_m, c.linear_speed_m_s))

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
        pos = self._open_position
        near = pos_of_width(self.log.measurement.Y0_cm / 100 + c.near_gap_m)  # fine steps from here on
        deadline = clock.now() + c.close_timeout_s
        early = int(np.floor(pos_of_width(self.log.measurement.Y0_cm / 100 + FAST_CLOSING_GAP_M)))
        if self.schedule.fast_closing and pos < early:
            # One request to near the fruit at a moderate speed (FAST_CLOSING_SPE): at full speed the pads' momentum
            # reads as force on the load cells and carries the fingers into a soft fruit.
            pos = early
            self._grip_until_there(pos, FAST_CLOSING_SPE, deadline, 0.01)
        last, increment = 0.0, 0.0  # increment: the force the last touching step added, per count
        while True:
            touching = last > c.contact_force_n
            fine = touching or pos >= near
            # The fast schedule strides two counts in contact too while even two more counts' force at the last
            # rate, twice over, stays below the target (a stiff fruit's long climb); a probe steps singly (its fit).
            far = self.schedule.fast_closing and touching and not probing and last + 4 * increment < target
            stride = 2 if far or not fine else 1
            pos += stride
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
                increment = max(force - last, 0.0) / stride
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
            last, setpoint, self.envelope, self.truth, self.config.cell_limits
        )
        self._event(
            f"holding at POS {pos}: {last:.3f} N (target {target:.3f} N, set-point {setpoint.F_set_N:.3f} N); "
            f"transport at {self.log.transport_accel_m_s2:.2f} m/s2"
        )

    def _unprobeable(self, setpoint: SetPoint) -> str:
        """Why probing this fruit cannot decide it ("" when it can): the counts the pads give below the probe's
        ceiling, at the force per count of the two pad layers and the fruit (Hertz at the model's E*) in series at
        that force, are fewer than the stiffness fit needs. Refused at once, the fruit costs no approach."""
        m, ceiling = self.log.measurement, self._probe_ceiling_n(setpoint)
        r1, r1p = pinch_radii_m(m.Y0_cm / 100, m.Z0_cm / 100)
        e_star = float(effective_modulus_pa(setpoint.E_kPa * 1e3, setpoint.nu))
        fruit = float(two_plate_deformation_m(ceiling, float(r1), float(r1p), e_star)) / (1.5 * ceiling)
        per_count_n = STROKE_PER_COUNT_M / (2.0 * self.pads.compliance_m_n + fruit)
        counts = int(ceiling / per_count_n)
        if counts >= MIN_POINTS:
            return ""
        return (
            f"{setpoint.reason}; no probe: about {counts} POS counts of {per_count_n:.3f} N below its ceiling "
            f"{ceiling:.3f} N, fewer than the {MIN_POINTS} the stiffness fit needs"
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
        c, motion = self.config, self.schedule.motion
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
        home = np.asarray(c.home_q, float)
        if self.schedule.settle_every_move:
            self._open()
            self._mark("retreat")
            self._move_linear(_shifted(place, -c.approach_offset_m * place[:3, 2]), motion.free_accel_m_s2, "retreat")
            self._mark("home")
            move_joints(
                self.robot, home, motion.joint_speed_rad_s, motion.joint_accel_rad_s2, True, c.cell_limits.tcp_speed_m_s
            )
        else:
            self._release_while_retreating(place)
            self._mark("home")
            # Straight home: at the cell's TCP speed limit the line is the shortest way (a joint move's TCP curves).
            # No settle: the next fruit's perception needs the arm out of view, not at rest, and its first plan
            # starts from this one's last target.
            self._move_linear(tool_pose(home), motion.free_accel_m_s2, "home", stop=False)
        self._mark("ready")

    def _release_while_retreating(self, place: np.ndarray) -> None:
        """The pads open, and the arm backs off as soon as they have let go of the fruit, straight out along the
        approach axis until the pads' leading edges clear the fruit's end."""
        c, robot = self.config, self.robot
        deadline = robot.clock.now() + OPEN_TIMEOUT_S
        robot.send_action(robot.hold(GripperRequest(self._open_position, 255, 0)))
        while robot.load_cell.observe().force_n > c.contact_force_n and robot.clock.now() < deadline:
            robot.wait(robot.arm.period_s)
        self._mark("retreat")
        clear = _shifted(place, -self._pad_pass_m * place[:3, 2])
        self._move_linear(clear, self.schedule.motion.free_accel_m_s2, "retreat", stop=False)
        self._wait_for_gripper(deadline, robot.arm.period_s)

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
            # A fruit vision refused for its envelope alone (F_set > 0) is the in-hand decision's to make, where the
            # pads can give the probe's fit its counts below the probe's ceiling.
            probe = self.policy.probes and setpoint.F_set_N > 0 and not setpoint.feasible
            reason = setpoint.reason if not probe else self._unprobeable(setpoint)
            if not setpoint.feasible and (not probe or reason):
                self.log.outcome, self.log.reason = "refused", reason
                self._event(f"refused: {reason}")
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
