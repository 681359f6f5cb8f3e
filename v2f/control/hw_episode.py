"""Episodes on the hardware backend (`v2f run --backend hw`), the twin-backed emulator as a subprocess for dry runs
(`--emulate`), and the sim-to-real handoff checks (`v2f handoff`)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from v2f.control.checks import CHECKS_SCHEMA, EpisodeChecks, grip_checks, seen_on_place_stand
from v2f.control.controller import LOG_SCHEMA, EpisodeLog
from v2f.control.episode import EPISODE_SCHEMA, EpisodeConfig, recording_meta
from v2f.control.learned import make_controller
from v2f.control.policy import Policy
from v2f.control.recorder import EpisodeRecorder, RecorderConfig, goal_of
from v2f.control.weighing import weigh_pad
from v2f.errors import InputError
from v2f.hw.config import HardwareConfig
from v2f.hw.safety import SafetyRecord
from v2f.robot.gripper_2f85 import TCP_OFFSET_M, TOOL_OFFSET_M
from v2f.robot.pads import episode_pads
from v2f.schema import FINITE, Format, boolean, exactly, of_dataclass, optional, sized, text
from v2f.vision.measure import stereo_depth
from v2f.vision.segmenters import make_segmenter

HW_RESULT_FORMAT = Format(
    "result.json",
    "v2f-cell-result/2",
    {
        "backend": exactly("hw"),
        "hardware": of_dataclass(HardwareConfig, source=text),
        "episode": EPISODE_SCHEMA,
        "log": LOG_SCHEMA,
        "safety": [of_dataclass(SafetyRecord)],
        "checks": CHECKS_SCHEMA,
        "emulator": optional(
            {
                "time_s": FINITE,
                "peak_force_n": FINITE,
                "fruit_position_m": sized(FINITE, 3, 3),
                "fruit_on_place_stand": boolean,
                "controller_events": [text],
            }
        ),
        "model": text,
    },
    "cell episode result",
)


@dataclass(frozen=True)
class HwEpisodeResult:
    """One episode on the cell: what the controller did, what the safety layer tripped on, and the checks the cell
    can make (no twin to measure slip or damage in)."""

    hardware: HardwareConfig
    episode: EpisodeConfig
    log: EpisodeLog
    safety: list[dict]
    checks: EpisodeChecks

    def to_json(self) -> dict:
        hardware = dataclasses.asdict(replace(self.hardware, source=None)) | {"source": str(self.hardware.source)}
        return {
            "backend": "hw",
            "hardware": hardware,
            "episode": dataclasses.asdict(self.episode),
            "log": self.log.to_json(),
            "safety": self.safety,
            "checks": self.checks.to_json(),
        }


def run_hw_episode(
    hw: HardwareConfig,
    episode: EpisodeConfig,
    model,
    metadata: dict,
    policy: Policy | None = None,
    record_to: Path | None = None,
) -> HwEpisodeResult:
    """The controller on the hardware backend behind the safety layer, with `policy` (v2f by default); with
    `record_to`, the episode's recording is written there."""
    from v2f.hw.backend import hw_robot

    if policy is not None and policy.needs_truth:
        raise InputError("--policy oracle: needs the twin's truth; the hardware backend has none")
    if policy is not None:
        policy.check_model(model)  # before any device is connected

    robot, monitor = hw_robot(hw, stereo_depth)
    controller = make_controller(
        robot,
        model,
        make_segmenter(episode.vision),
        episode.vision,
        episode.envelope,
        replace(episode.controller, pads=episode_pads(episode.controller.pads, episode.scene.pads)),
        metadata["eps_y_prior"],
        policy,
    )
    home_q = np.asarray(episode.controller.home_q, float)
    controller.connect_check = lambda: weigh_pad(robot, home_q, hw.loadcell.pad_mass_g / 1e3).summary()
    # No camera frames on the cell: each one costs the ZED driver a capture (and the emulator a render) in the
    # servo loop's thread, which stalls the 8 ms stream; the perceive and re-scan frames are in the log.
    recorder = None
    if record_to is not None:
        recorder = EpisodeRecorder(robot, RecorderConfig(camera_hz=0.0), goal_of(controller.log))
    try:
        log = controller.run(episode.cultivar, episode.hydration)
    finally:
        for device in (robot.camera, robot.load_cell, robot.gripper, robot.arm):
            try:
                device.disconnect()
            except Exception as exc:  # a dead device cannot be closed cleanly; nothing else to do
                controller.log.events.append(f"disconnect: {exc}")
    # The cell has no twin to judge it: a placed fruit must also be seen where it was placed.
    seen = seen_on_place_stand(log, episode.controller.place_offset_m) if log.outcome == "placed" else None
    if seen is False:
        log.outcome, log.reason = "lost", "the re-scan did not find the fruit on the place stand"
    checks = EpisodeChecks(
        log.outcome,
        log.reason,
        **grip_checks(log, episode.envelope),
        seen_on_place_stand=seen,
        success=bool(seen),
    )
    if recorder is not None:
        recorder.save(record_to, recording_meta("hw", episode, log, checks))
    return HwEpisodeResult(hw, episode, log, monitor.to_json(), checks)


@contextmanager
def emulated_workcell(episode: EpisodeConfig, directory: Path, host: str, scene_toml: Path | None):
    """Start `v2f hw emulate` for the episode's fruit in a subprocess; yield its generated hardware config."""
    command = [
        sys.executable,
        "-m",
        "v2f.cli",
        "hw",
        "emulate",
        "--dir",
        str(directory),
        "--host",
        host,
        "--cultivar",
        episode.cultivar,
        "--hydration",
        episode.hydration,
        "--seed",
        str(episode.seed),
    ]
    if scene_toml is not None:
        command += ["--config", str(scene_toml)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        if not line:
            raise InputError(f"--emulate: the emulator did not start (exit status {process.wait()})")
        yield json.loads(line)
        process.terminate()
        process.wait(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def emulator_summary(host: str) -> dict:
    from v2f.hw.backend import dashboard_query

    return json.loads(dashboard_query(host, ["emulate summary"])["emulate summary"])


# --- handoff -------------------------------------------------------------------------------------------------------


def handoff_checks(hw: HardwareConfig, episode: EpisodeConfig) -> list[dict]:
    """Do the twin and the cell agree on what the controller relies on? One row per check."""
    from v2f.hw.zed import StereoCalibration
    from v2f.sim.render import camera_intrinsics
    from v2f.sim.scene import CAMERAS
    from v2f.sim.snapshot import make_twin

    rows = []

    def check(name: str, ok: bool, twin, cell, note: str = "") -> None:
        rows.append({"check": name, "ok": bool(ok), "twin": twin, "cell": cell, "note": note})

    tcp = np.asarray(hw.robot.tcp_offset_m, float)
    check(
        "TCP offset (m)",
        np.allclose(tcp, TOOL_OFFSET_M, atol=1e-3),
        list(TOOL_OFFSET_M),
        tcp.tolist(),
        f"the controller's IK and the twin use the fingertip centre {TCP_OFFSET_M} m along the flange z",
    )
    s = episode.scene
    twin_k = {
        "width": s.camera_width,
        "height": s.camera_height,
        "fx": s.camera_fx,
        "fy": s.camera_fy,
        "cx": s.camera_cx,
        "cy": s.camera_cy,
        "baseline_m": s.camera_baseline_m,
    }
    try:
        calibration = StereoCalibration.from_zed_conf(hw.calibration_path(), hw.camera.resolution)
        k = calibration.left_matrix
        cell_k = {
            "width": calibration.size[0],
            "height": calibration.size[1],
            "fx": k[0, 0],
            "fy": k[1, 1],
            "cx": k[0, 2],
            "cy": k[1, 2],
            "baseline_m": calibration.baseline_m(),
        }
        agree = all(abs(twin_k[key] - cell_k[key]) <= (0.02 * abs(twin_k[key]) + 1e-3) for key in twin_k)
        check(
            "camera intrinsics",
            agree,
            twin_k,
            {k_: float(v) for k_, v in cell_k.items()},
            "within 2 %: set [scene] camera_* to the cell's calibration",
        )
    except InputError as exc:
        check("camera intrinsics", False, twin_k, None, str(exc))
    if hw.camera.camera_to_base:
        twin = make_twin(s, episode.cultivar, episode.hydration, episode.seed)
        pose = np.asarray(camera_intrinsics(twin)["extrinsics"][CAMERAS[0]]["camera_to_world"])
        pose[:3, 3] -= np.asarray(s.robot_base_m)
        cell = np.asarray(hw.camera.camera_to_base).reshape(4, 4)
        moved = float(np.linalg.norm(pose[:3, 3] - cell[:3, 3]))
        check(
            "camera pose (m)",
            moved < 0.01 and np.allclose(pose[:3, :3], cell[:3, :3], atol=0.02),
            pose[:3, 3].round(4).tolist(),
            cell[:3, 3].round(4).tolist(),
            f"{moved * 1e3:.1f} mm apart",
        )
    else:
        check("camera pose (m)", False, None, None, "[camera] camera_to_base is empty: no hand-eye calibration")
    mu_twin, mu_model = s.pad_friction, episode.envelope.friction_coefficient
    check(
        "pad friction",
        abs(mu_twin - mu_model) < 1e-9,
        mu_twin,
        mu_model,
        "the envelope's Coulomb minimum uses the friction the twin simulates",
    )
    limit = episode.controller.hard_force_limit_n
    check(
        "force limits",
        hw.safety.max_force_n > 0 and (limit == 0 or limit <= hw.safety.max_force_n),
        {"controller_hard_limit_n": limit or "F_y"},
        {"safety_max_force_n": hw.safety.max_force_n},
        "the safety layer's absolute limit must not be below the controller's",
    )
    c = episode.controller
    check(
        "speed limits",
        c.linear_speed_m_s <= hw.safety.max_tcp_speed_m_s and c.joint_speed_rad_s <= hw.safety.max_joint_speed_rad_s,
        {"linear_m_s": c.linear_speed_m_s, "joint_rad_s": c.joint_speed_rad_s},
        {"linear_m_s": hw.safety.max_tcp_speed_m_s, "joint_rad_s": hw.safety.max_joint_speed_rad_s},
        "the cell's clamps would otherwise change the twin's motion",
    )
    preset, safety = c.cell_limits, hw.safety
    check(
        "cell preset",
        preset.tcp_speed_m_s <= safety.max_tcp_speed_m_s
        and preset.tcp_accel_m_s2 <= safety.max_tcp_accel_m_s2
        and preset.joint_speed_rad_s <= safety.max_joint_speed_rad_s
        and preset.joint_accel_rad_s2 <= safety.max_joint_accel_rad_s2,
        {"cell": preset.name, "tcp_m_s": preset.tcp_speed_m_s, "joint_rad_s": preset.joint_speed_rad_s},
        {"tcp_m_s": safety.max_tcp_speed_m_s, "joint_rad_s": safety.max_joint_speed_rad_s},
        "+fast moves at the preset's limits: a safety layer set tighter would slow or stop every motion",
    )
    return rows
