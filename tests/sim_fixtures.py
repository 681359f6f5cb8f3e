"""Helpers shared by the twin tests: a date held between the pads in zero gravity, and a settled squeeze."""

from __future__ import annotations

import mujoco
import numpy as np

from v2f.sim.gripper import RobotiqFirmware


def hold_between_pads(twin) -> None:
    """Switch gravity off and put the date at the pinch point, its width along the pinch axis."""
    m, d, ids = twin.model, twin.data, twin.ids
    m.opt.gravity[:] = 0.0
    gripper = d.site_xmat[ids.tcp_site].reshape(3, 3)
    # Date axes in the gripper frame: length along the approach (z), width along the pinch axis (y).
    rot = gripper @ np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(-1))
    adr = m.jnt_qposadr[m.body_jntadr[ids.date_body]]
    d.qpos[adr : adr + 3] = d.site_xpos[ids.tcp_site]
    d.qpos[adr + 3 : adr + 7] = quat
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)


def pad_contact(twin, side: int = 0) -> tuple[float, float]:
    """(normal force N, penetration m) of the pad-date contact on one side; zeros when apart."""
    m, d, ids = twin.model, twin.data, twin.ids
    for k, c in enumerate(d.contact[: d.ncon]):
        if {int(c.geom1), int(c.geom2)} == {ids.pads[side], ids.date_collision}:
            wrench = np.zeros(6)
            mujoco.mj_contactForce(m, d, k, wrench)
            return float(wrench[0]), float(-c.dist)
    return 0.0, 0.0


def load_cell_n(twin, side: int = 0) -> float:
    adr = twin.ids.load_cell_adr[side]
    return float(twin.data.sensordata[adr + 2])


def run(twin, firmware: RobotiqFirmware, seconds: float) -> None:
    for _ in range(round(seconds / twin.model.opt.timestep)):
        firmware.step(twin.model.opt.timestep)
        mujoco.mj_step(twin.model, twin.data)


def approach(twin, firmware: RobotiqFirmware, gap_m: float = 1e-3) -> None:
    """Close fast to `gap_m` short of the date's width, so the squeeze starts from a near touch."""
    from v2f.robot.gripper_2f85 import pos_of_width

    firmware.request(int(pos_of_width(twin.date.mesh.width_m + gap_m)), speed=255)
    run(twin, firmware, 0.8)
