"""One V2F episode in the twin, with the checks the paper's Table III reports.

The controller runs on the sim backend; afterwards the twin's ground truth judges it: the analytic Coulomb margin
from the measured hold force, simulated slip (the fruit's displacement relative to the pads), the peak Hertz
contact pressure against the fruit's bioyield pressure, the residual deformation from the constitutive model driven
by the recorded penetration history, and the re-scan of the deformed mesh.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

import v2f.sim  # noqa: F401  (GL backend first)
from v2f.control.checks import EpisodeChecks, grip_checks
from v2f.control.controller import ControllerConfig, EpisodeLog
from v2f.control.learned import make_controller
from v2f.control.policy import FruitTruth, Policy
from v2f.control.recorder import EpisodeRecorder, RecorderConfig, goal_of
from v2f.errors import InputError
from v2f.lab.sampling import material_of
from v2f.model.setpoint import GraspEnvelopeConfig
from v2f.physics.fruit import FruitBody
from v2f.robot.pads import PAD_FRICTION, episode_pads
from v2f.robot.so3 import matvec3
from v2f.robot.ur10e import HOME_Q
from v2f.schema import of_dataclass
from v2f.sim.backend import SimWorld, sim_robot
from v2f.sim.config import SceneConfig
from v2f.sim.contact import twin_bioyield_force_n
from v2f.sim.layout import layout_problem
from v2f.sim.scene import DateInstance, Twin
from v2f.sim.snapshot import make_twin
from v2f.vision.config import VisionConfig
from v2f.vision.pipeline import measure_frame
from v2f.vision.segmenters import make_segmenter

SLIP_THRESHOLD_M = 0.002  # fruit displacement relative to the pads that counts as slip
DROP_THRESHOLD_M = 0.015


@dataclass(frozen=True)
class EpisodeConfig:
    cultivar: str = "Ajwa"
    hydration: str = "Normal"
    seed: int = 0
    # Silicone pads on a date's skin: PAD_FRICTION in the twin and in the envelope alike (an assumption; the paper's
    # conservative 0.3 leaves Sagai's envelope empty, see docs/model.md).
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(pad_friction=PAD_FRICTION))
    vision: VisionConfig = field(default_factory=VisionConfig)
    envelope: GraspEnvelopeConfig = field(
        default_factory=lambda: GraspEnvelopeConfig(friction_coefficient=PAD_FRICTION)
    )
    controller: ControllerConfig = field(default_factory=ControllerConfig)


EPISODE_SCHEMA = of_dataclass(EpisodeConfig)  # its types and shapes; `config_from_json` checks every range


@dataclass
class EpisodeResult:
    config: EpisodeConfig
    log: EpisodeLog
    world: SimWorld
    checks: EpisodeChecks
    recorder: EpisodeRecorder | None = None

    def recording_meta(self) -> dict:
        return recording_meta("sim", self.config, self.log, self.checks)

    def table_row(self) -> dict:
        c, s = self.checks, self.log.setpoint
        nan = float("nan")
        return {
            "cultivar": self.config.cultivar,
            "hydration": self.config.hydration,
            "area_cm2": round(self.log.measurement.A0_cm2, 3) if self.log.measurement else float("nan"),
            "predicted_force_N": round(s.F_set_N, 3) if s else float("nan"),
            "residual_mm": round(nan if c.residual_mm is None else c.residual_mm, 4),
            "slip_margin": round(nan if c.slip_margin is None else c.slip_margin, 3),
            "bioyield_margin": round(nan if c.bioyield_margin is None else c.bioyield_margin, 3),
            "success": c.success,
        }

    def to_json(self) -> dict:
        return {
            "config": asdict(self.config),
            "log": self.log.to_json(),
            "checks": self.checks.to_json(),
            "table_row": self.table_row(),
        }


def recording_meta(backend: str, config: EpisodeConfig, log: EpisodeLog, checks: EpisodeChecks) -> dict:
    """What a recording of an episode says about it (recording.json's "episode"), on either backend."""
    return {
        "backend": backend,
        "policy": log.policy,
        "cultivar": config.cultivar,
        "hydration": config.hydration,
        "seed": config.seed,
        "outcome": log.outcome,
        "checks": checks.to_json(),
    }


def _phase_window(log: EpisodeLog, world: SimWorld, start: str, end: str):
    t0, t1 = log.phase_times_s.get(start), log.phase_times_s.get(end)
    if t0 is None or t1 is None:
        return []
    return [s for s in world.samples if t0 <= s.time_s <= t1]


def simulated_slip_m(log: EpisodeLog, world: SimWorld) -> tuple[float, float]:
    """Largest displacement of the fruit relative to the TCP during lift and transport, and at the end of it."""
    window = _phase_window(log, world, "lift", "release")
    if not window:
        return 0.0, 0.0

    def relative(sample) -> np.ndarray:
        return matvec3(sample.tcp_pose[:3, :3].T, sample.fruit_pose[:3] - sample.tcp_pose[:3, 3])

    start = relative(window[0])
    offsets = [math.dist(relative(s), start) for s in window]
    return max(offsets), offsets[-1]


def peak_contact_pressure_pa(world: SimWorld, fruit: FruitBody, bioyield_pressure_pa: float) -> float:
    """Peak Hertz pressure of the episode from the twin's indentation: p0 grows as sqrt(delta), and the constitutive
    model puts p0 = p_y at its bioyield deformation D_y, so p_peak = p_y sqrt(D_peak / D_y)."""
    peak = max((s.penetration_m[0] + s.penetration_m[1] for s in world.samples), default=0.0)
    return float(bioyield_pressure_pa * np.sqrt(peak / fruit.bioyield_deformation_m[0]))


def residual_deformation_m(world: SimWorld, fruit: FruitBody, release_s: float, rescan_s: float) -> float:
    """Drive the constitutive model with the twin's plate-to-plate penetration history; residual at the re-scan."""
    fruit.reset()
    previous = world.samples[0].time_s
    for s in world.samples[1:]:
        fruit.step(s.penetration_m[0] + s.penetration_m[1], s.time_s - previous)
        previous = s.time_s
    return float(fruit.residual_deformation_m(max(rescan_s - release_s, 0.0))[0])


def rescan_residual_mm(
    world: SimWorld, date: DateInstance, set_per_side_m: float, vision: VisionConfig, segmenter
) -> float | None:
    """L0 - L_after across the pinch axis: the intact and the flattened mesh rendered at the fruit's final pose;
    None when the camera does not see the fruit there (the episode's outcome, not an input error)."""
    import mujoco

    from v2f.robot.camera import Intrinsics
    from v2f.sim.render import StereoRenderer, camera_intrinsics

    final = world.samples[-1].qpos
    widths = []
    for flat in (0.0, set_per_side_m):
        deformed = DateInstance(date.sample, date.mesh, date.position_m, date.yaw_rad, flat)
        twin = Twin(world.twin.config, deformed, seed=world.twin.seed)
        twin.data.qpos[:] = final
        mujoco.mj_forward(twin.model, twin.data)
        with StereoRenderer(twin) as renderer:
            rgb, depth = renderer.rgb(), renderer.depth()
        vision_all = replace(vision, multiple="measure")
        try:
            detections = measure_frame(
                rgb, depth, Intrinsics.from_json(camera_intrinsics(twin)), vision_all, segmenter, source="re-scan"
            )
        except InputError:
            return None
        place = twin.data.xpos[twin.ids.date_body]
        nearest = min(detections, key=lambda d: math.dist(d.measurement.centre_m[:2], place[:2]))
        widths.append(nearest.measurement.Y0_cm * 10)
    return widths[0] - widths[1]


def fruit_truth(twin: Twin) -> FruitTruth:
    """The twin's fruit as the oracle knows it: the force at its bioyield deformation on the loading curve the pad
    contact is calibrated to (the lab's rate), where the twin counts damage; its simulated mass; the pads' friction."""
    sample = twin.date.sample
    fruit = FruitBody(sample.width_m, sample.length_m, material_of([sample]))
    return FruitTruth(
        twin_bioyield_force_n(fruit), sample.mass_kg * twin.config.density_scale, twin.config.pad_friction
    )


def run_episode(
    config: EpisodeConfig,
    model,
    metadata: dict,
    segmenter=None,
    rescan_deformed: bool = True,
    policy: Policy | None = None,
    record: RecorderConfig | None = None,
):
    """Build the twin for the episode's fruit, run the controller (with `policy`, v2f by default) on the sim
    backend, judge the result; with `record`, record it at the protocol boundary."""
    c = config.controller
    if problem := layout_problem(config.scene, c.home_q, c.place_offset_m, c.approach_offset_m):
        raise InputError(f"layout: {problem}")
    segmenter = segmenter or make_segmenter(config.vision)
    twin = make_twin(config.scene, config.cultivar, config.hydration, config.seed)
    if not np.array_equal(c.home_q, HOME_Q):
        twin.set_arm_home(np.asarray(c.home_q, float))
    world = SimWorld(twin, seed=config.seed)
    robot = sim_robot(world)
    truth = fruit_truth(twin)
    controller = make_controller(
        robot,
        model,
        segmenter,
        config.vision,
        config.envelope,
        replace(config.controller, pads=episode_pads(config.controller.pads, config.scene.pads)),
        metadata["eps_y_prior"],
        policy,
        truth if policy is not None and policy.needs_truth else None,
    )
    recorder = EpisodeRecorder(robot, record, goal_of(controller.log)) if record is not None else None
    log = controller.run(config.cultivar, config.hydration)
    robot.disconnect()
    checks = judge(log, world, twin, config, segmenter, rescan_deformed)
    return EpisodeResult(config, log, world, checks, recorder)


def judge(
    log: EpisodeLog, world: SimWorld, twin: Twin, config: EpisodeConfig, segmenter, rescan_deformed: bool
) -> EpisodeChecks:
    sample = twin.date.sample
    fruit = FruitBody(sample.width_m, sample.length_m, material_of([sample]))
    checks = grip_checks(log, config.envelope)
    bioyield_force = fruit_truth(twin).bioyield_force_n
    warnings = world.mujoco_warnings()
    if not checks:
        return EpisodeChecks(log.outcome, log.reason, bioyield_force_N=bioyield_force, mujoco_warnings=warnings)
    checks["bioyield_force_N"] = bioyield_force
    checks["mujoco_warnings"] = warnings
    slip_max, slip_end = simulated_slip_m(log, world)
    checks["simulated_slip_mm"] = slip_max * 1e3
    checks["slip"] = slip_max > SLIP_THRESHOLD_M
    checks["drop"] = slip_end > DROP_THRESHOLD_M
    peak_pressure = peak_contact_pressure_pa(world, fruit, sample.bioyield_pressure_pa)
    checks["peak_deformation_mm"] = max(s.penetration_m[0] + s.penetration_m[1] for s in world.samples) * 1e3
    checks["bioyield_deformation_mm"] = float(fruit.bioyield_deformation_m[0]) * 1e3
    checks["peak_contact_force_N"] = max((max(s.contact_force_n) for s in world.samples), default=0.0)
    checks["peak_pressure_kPa"] = peak_pressure / 1e3
    checks["bioyield_pressure_kPa"] = sample.bioyield_pressure_pa / 1e3
    checks["bioyield_margin"] = sample.bioyield_pressure_pa / peak_pressure if peak_pressure > 0 else float("inf")
    checks["damage"] = peak_pressure >= sample.bioyield_pressure_pa
    release, rescan = log.phase_times_s.get("release"), log.phase_times_s.get("rescan")
    if release is not None:
        residual = residual_deformation_m(world, fruit, release, rescan or world.samples[-1].time_s)
        checks["residual_mm"] = residual * 1e3
        checks["residual_over_bioyield_deformation"] = residual / float(fruit.bioyield_deformation_m[0])
        if rescan_deformed and log.outcome == "placed":
            rescanned = rescan_residual_mm(world, twin.date, residual / 2, config.vision, segmenter)
            if rescanned is None:
                log.outcome, log.reason = "lost", "the judge's re-scan found no fruit where the fruit lies"
            else:
                checks["rescan_residual_mm"] = rescanned
    success = bool(log.outcome == "placed" and not checks["slip"] and not checks["drop"] and not checks["damage"])
    return EpisodeChecks(log.outcome, log.reason, **checks, success=success)
