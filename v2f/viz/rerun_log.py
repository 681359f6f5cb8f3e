"""Rerun recordings: camera frames with the date's mask and contour, the vision measurements, the force trace,
gripper width, the fruit's and the TCP's 3D poses and the arm's links, on the episode's simulated clock."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from v2f.io import atomic_write

TRANSFORM_HZ = 50.0


def _quat_xyzw(wxyz: np.ndarray) -> list[float]:
    return [float(wxyz[1]), float(wxyz[2]), float(wxyz[3]), float(wxyz[0])]


def _mat_quat_xyzw(rot: np.ndarray) -> list[float]:
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(-1))
    return _quat_xyzw(quat)


def log_vision(rec, entity: str, image: np.ndarray, mask: np.ndarray | None, contour, measurement) -> None:
    import rerun as rr

    rec.log(f"{entity}/image", rr.Image(image))
    if mask is not None:
        rec.log(f"{entity}/mask", rr.SegmentationImage(mask.astype(np.uint8)))
    if contour is not None:
        points = np.asarray(contour, float)
        rec.log(f"{entity}/contour", rr.LineStrips2D([np.vstack([points, points[:1]])], colors=[[255, 40, 40]]))
    if measurement is not None:
        text = (
            f"Y0 {measurement.Y0_cm:.3f} cm  Z0 {measurement.Z0_cm:.3f} cm  A0 {measurement.A0_cm2:.3f} cm2  "
            f"V0 {measurement.V0_cm3:.3f} cm3  orientation {measurement.orientation_deg:.1f} deg"
        )
        rec.log(f"{entity}/measurement", rr.TextLog(text))


def log_episode(rec, name: str, result) -> None:
    """One episode under `name/`: its simulated clock starts at zero."""
    import rerun as rr

    log, world, checks = result.log, result.world, result.checks
    times = log.phase_times_s
    if "perceive" in log.images:
        rec.set_time("sim_time", duration=times.get("perceive", 0.0))
        log_vision(
            rec,
            f"{name}/camera/perceive",
            log.images["perceive"],
            log.images.get("perceive_mask"),
            log.contour,
            log.measurement,
        )
    for text in log.events:
        t = float(text.split(" s ")[0])
        rec.set_time("sim_time", duration=t)
        rec.log(f"{name}/events", rr.TextLog(text.split(" s ", 1)[1].strip()))
    import mujoco

    model, ids = world.model, world.ids
    data = mujoco.MjData(model)  # a scratch copy for the link poses
    every = max(1, round(world.record_hz / TRANSFORM_HZ))
    date = world.twin.date
    rec.log(
        f"{name}/world/fruit/shape",
        rr.Ellipsoids3D(
            half_sizes=[[date.mesh.length_m / 2, date.mesh.width_m / 2, date.mesh.thickness_m / 2]],
            colors=[[140, 80, 30]],
        ),
        static=True,
    )
    for sample in world.samples[::every]:
        rec.set_time("sim_time", duration=sample.time_s)
        rec.log(f"{name}/load_cell_N", rr.Scalars(sample.load_cell_n))
        rec.log(f"{name}/gripper_width_mm", rr.Scalars(sample.gripper_width_m * 1e3))
        rec.log(f"{name}/contact_force_N", rr.Scalars(list(sample.contact_force_n)))
        rec.log(f"{name}/penetration_mm", rr.Scalars([p * 1e3 for p in sample.penetration_m]))
        rec.log(
            f"{name}/world/fruit",
            rr.Transform3D(
                translation=sample.fruit_pose[:3], quaternion=rr.Quaternion(xyzw=_quat_xyzw(sample.fruit_pose[3:]))
            ),
        )
        rec.log(
            f"{name}/world/tcp",
            rr.Transform3D(
                translation=sample.tcp_pose[:3, 3],
                quaternion=rr.Quaternion(xyzw=_mat_quat_xyzw(sample.tcp_pose[:3, :3])),
            ),
        )
        # The arm as a chain of link origins, from the recorded joint angles.
        data.qpos[:] = sample.qpos
        mujoco.mj_kinematics(model, data)
        chain = [data.xpos[model.jnt_bodyid[j]] for j in ids.arm_joints] + [data.site_xpos[ids.tcp_site]]
        rec.log(f"{name}/world/arm", rr.LineStrips3D([np.array(chain)], colors=[[120, 170, 210]]))
    if "rescan" in log.images:
        rec.set_time("sim_time", duration=times.get("rescan", 0.0))
        log_vision(rec, f"{name}/camera/rescan", log.images["rescan"], None, log.rescan_contour, log.rescan)
    rec.set_time("sim_time", duration=world.samples[-1].time_s)
    rec.log(
        f"{name}/checks",
        rr.TextLog(", ".join(f"{k}={v}" for k, v in checks.to_json().items() if isinstance(v, bool | str))),
    )


def write_recording(path: Path, episodes: dict) -> None:
    """All episodes (name -> EpisodeResult) into one .rrd file, written atomically."""
    import rerun as rr

    def write(tmp: Path) -> None:
        rec = rr.RecordingStream("v2f")
        rec.save(str(tmp))
        for name, result in episodes.items():
            log_episode(rec, name, result)
        rec.flush()
        rec.disconnect()

    atomic_write(Path(path), write)
