"""The twin scene in the style of Menagerie's model tests: compile, step, kinematics, gripper, load cell, camera."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from sim_fixtures import approach, hold_between_pads, load_cell_n, pad_contact, run

from v2f.lab.sampling import draw_fruit, material_of, sample_rng
from v2f.physics.fruit import FruitBody
from v2f.robot.gripper_2f85 import pos_of_width, width_of_pos
from v2f.robot.ur10e import dh_forward_kinematics
from v2f.sim import gripper as robotiq
from v2f.sim.config import SceneConfig
from v2f.sim.contact import LAB_RATE_M_S, static_contact_force_n
from v2f.sim.render import StereoRenderer, camera_intrinsics
from v2f.sim.scene import Twin, build_spec
from v2f.sim.snapshot import export_scene, make_twin

CONFIG = SceneConfig()


def _variants():
    yield "no date", lambda: Twin(CONFIG, None)
    for cultivar in ("Ajwa", "Barhi", "Sagai"):
        yield cultivar, lambda c=cultivar: make_twin(CONFIG, c, "Normal", 0)
    yield "dried, no shadows", lambda: make_twin(SceneConfig(shadows=False), "Sagai", "Dried", 1)


@pytest.mark.parametrize("name,factory", list(_variants()), ids=[n for n, _ in _variants()])
def test_scene_compiles_and_steps_stably(name, factory):
    twin = factory()
    m, d = twin.model, twin.data
    rng = np.random.default_rng(0)
    home = d.ctrl.copy()
    for step in range(round(2.0 / m.opt.timestep)):
        if step % 100 == 0:
            d.ctrl[:6] = home[:6] + rng.normal(0.0, 0.02, 6)
            d.ctrl[6] = rng.uniform(0, 255)
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    assert not any(w.number for w in d.warning), [(i, w.number) for i, w in enumerate(d.warning) if w.number]
    if twin.date is not None:  # the date stayed on its stand
        assert np.linalg.norm(d.xpos[twin.ids.date_body] - twin.date.position_m) < 0.002


def test_arm_forward_kinematics_matches_dh():
    twin = Twin(CONFIG, None)
    m, d, ids = twin.model, twin.data, twin.ids
    base = np.array(CONFIG.robot_base_m)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        d.qpos[ids.arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        expected = dh_forward_kinematics(q)
        assert np.linalg.norm(d.site_xpos[ids.attachment_site] - base - expected[:3, 3]) < 1e-3
        assert np.allclose(d.site_xmat[ids.attachment_site].reshape(3, 3), expected[:3, :3], atol=1e-6)


def test_dh_forward_kinematics_matches_ur_published_home():
    # At zero joint angles the UR10e's flange sits at (a2 + a3, -(d4 + d6), d1 - d5) in UR's DH convention.
    pose = dh_forward_kinematics(np.zeros(6))
    assert np.allclose(pose[:3, 3], [-0.6127 - 0.57155, -(0.17415 + 0.11655), 0.1807 - 0.11985], atol=1e-9)


def _gripper_twin() -> tuple[Twin, robotiq.RobotiqFirmware]:
    twin = Twin(CONFIG, None)
    firmware = robotiq.RobotiqFirmware(twin.model, twin.data)
    firmware.activate()
    return twin, firmware


@pytest.mark.parametrize("spe,expected_speed", [(255, 0.150), (128, 0.0853), (0, 0.020)])
def test_gripper_closing_speed_follows_spe(spe, expected_speed):
    twin, firmware = _gripper_twin()
    firmware.request(255, speed=spe)
    widths = []
    for _ in range(round(0.25 / twin.model.opt.timestep)):
        firmware.step(twin.model.opt.timestep)
        mujoco.mj_step(twin.model, twin.data)
        widths.append(firmware.width_m())
    rates = -np.diff(widths[50:]) / twin.model.opt.timestep  # after the first 50 ms
    assert rates.max() == pytest.approx(expected_speed, rel=0.05)


def test_gripper_stroke():
    twin, firmware = _gripper_twin()
    assert firmware.width_m() == pytest.approx(0.085, abs=5e-4)
    firmware.request(255, speed=255)
    run(twin, firmware, 1.0)
    assert firmware.width_m() < 1e-3  # fully closed
    firmware.request(0, speed=255)
    run(twin, firmware, 1.0)
    assert firmware.width_m() == pytest.approx(0.085, abs=5e-4)
    assert width_of_pos(3) == pytest.approx(0.085) and width_of_pos(230) == pytest.approx(0.0)


@pytest.mark.parametrize("force_register,expected_n", [(0, 20.0), (128, 127.9), (255, 235.0)])
def test_gripper_force_range_on_a_rigid_block(force_register, expected_n):
    rng = np.random.default_rng(0)
    spec, _ = build_spec(CONFIG, None, rng)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    tcp = data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")].copy()
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")])
    # A free block in zero gravity: in equilibrium both pads must carry the same force.
    block = spec.worldbody.add_body(name="block", pos=tcp.tolist(), quat=quat.tolist())
    block.add_freejoint()
    block.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.02, 0.01], conaffinity=3, mass=0.05)
    spec.option.gravity = [0.0, 0.0, 0.0]
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    firmware = robotiq.RobotiqFirmware(model, data)
    firmware.activate()
    firmware.request(255, speed=255, force=force_register)
    for _ in range(1500):
        firmware.step(model.opt.timestep)
        mujoco.mj_step(model, data)
    # The fingers stop where both pad layers are fully compressed against the 40 mm block.
    assert firmware.width_m() == pytest.approx(0.04 - 2 * robotiq.PAD_LAYER_TRAVEL_M, abs=5e-3)
    for side in robotiq.SIDES:
        sensor = model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"{side}_load_cell")]
        assert data.sensordata[sensor + 2] == pytest.approx(expected_n, rel=0.02)
    assert firmware.registers.obj == 2  # stopped by an object while closing


def test_load_cell_reads_the_contact_normal_force():
    twin = make_twin(CONFIG, "Barhi", "Normal", 0, smooth=True)
    hold_between_pads(twin)
    firmware = robotiq.RobotiqFirmware(twin.model, twin.data)
    firmware.activate()
    approach(twin, firmware)
    firmware.request(round(pos_of_width(twin.date.mesh.width_m)) + 2, speed=0)
    run(twin, firmware, 1.0)
    for side in (0, 1):
        normal, _ = pad_contact(twin, side)
        assert normal > 0.1
        assert load_cell_n(twin, side) == pytest.approx(normal, rel=0.02)


def test_contact_law_matches_a_resting_body():
    # Independent truth: MuJoCo's own steady state for a free sphere on a plane under gravity.
    k, dmin, dmax, width, mass = 2000.0, 0.02, 0.05, 0.002, 0.012
    xml = f"""<mujoco><option timestep="0.0005"/><default><geom solref="-{k} -{2 * np.sqrt(k)}"
      solimp="{dmin} {dmax} {width} 0.5 1"/></default><worldbody><geom type="plane" size="1 1 .1"/>
      <body pos="0 0 0.02"><freejoint/><geom type="sphere" size="0.01" mass="{mass}"/></body></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    for _ in range(20000):
        mujoco.mj_step(model, data)
    penetration = 0.01 - data.qpos[2]
    force = static_contact_force_n(penetration, k, dmin, dmax, width, float(model.body_invweight0[1, 0]))
    assert force == pytest.approx(mass * 9.81, rel=1e-3)


@pytest.mark.parametrize("cultivar,hydration", [("Ajwa", "Normal"), ("Sagai", "Normal"), ("Barhi", "Dried")])
def test_pad_penetration_is_the_fruit_indentation(cultivar, hydration):
    """Squeeze slowly through the operating range: penetration stays within 20 % of the fruit's own indentation
    (its loading curve at the lab's rate)."""
    twin = make_twin(CONFIG, cultivar, hydration, 2, smooth=True)
    hold_between_pads(twin)
    sample = twin.date.sample
    fruit = FruitBody(sample.width_m, sample.length_m, material_of([sample]))
    grid_r = np.geomspace(1e-6, fruit.bioyield_deformation_m[0] / 2, 2000)
    grid_f = fruit.ramp_force_n(2 * grid_r, LAB_RATE_M_S)[:, 0]
    lo, hi = twin.calibration.force_range_n
    firmware = robotiq.RobotiqFirmware(twin.model, twin.data)
    firmware.activate()
    approach(twin, firmware)
    # Drive the servo directly with a slow, fractional ramp (quasi-static: the contact's period is ~15 ms).
    start_pos = pos_of_width(twin.date.mesh.width_m + 2e-4)
    act, dt = twin.ids.gripper_actuator, twin.model.opt.timestep
    checked = []
    for step in range(round(6.0 / dt)):
        twin.data.ctrl[act] = start_pos + 0.8 * step * dt
        mujoco.mj_step(twin.model, twin.data)
        if step % 50 == 0:
            force, penetration = pad_contact(twin)
            if force > hi:
                break
            if force >= lo:
                checked.append((force, penetration, float(np.interp(force, grid_f, grid_r))))
    assert len(checked) >= 10
    errors = [p / e - 1 for _, p, e in checked]
    assert max(np.abs(errors)) < 0.2, checked


def test_rendered_mask_area_matches_the_projected_ellipse():
    twin = make_twin(CONFIG, "Barhi", "Normal", 4, smooth=True)  # the camera looks straight down at the pick stand
    with StereoRenderer(twin) as renderer:
        mask = renderer.mask()
        depth = renderer.depth()
    k = camera_intrinsics(twin)
    centre = twin.data.xpos[twin.ids.date_body]
    distance = twin.data.cam_xpos[twin.ids.cameras[0]][2] - centre[2]
    mesh = twin.date.mesh
    expected_px = np.pi / 4 * mesh.width_m * mesh.length_m * k["fx"] * k["fy"] / distance**2
    assert mask.sum() == pytest.approx(expected_px, rel=0.03)
    # The depth at the top of the date is the camera height above it.
    top = twin.data.cam_xpos[twin.ids.cameras[0]][2] - (centre[2] + mesh.thickness_m / 2)
    assert depth[mask].min() == pytest.approx(top, abs=5e-4)
    # The mask's centroid is the projection of the date's centre through the intrinsics.
    pose = np.array(k["extrinsics"]["zed_left"]["camera_to_world"])
    in_camera = np.linalg.inv(pose) @ np.append(centre, 1.0)
    u = k["fx"] * in_camera[0] / in_camera[2] + k["cx"]
    v = k["fy"] * in_camera[1] / in_camera[2] + k["cy"]
    rows, cols = np.nonzero(mask)
    assert cols.mean() + 0.5 == pytest.approx(u, abs=0.5) and rows.mean() + 0.5 == pytest.approx(v, abs=0.5)


def test_export_opens_in_stock_mujoco(tmp_path):
    twin = make_twin(CONFIG, "Sagai", "Normal", 0)
    path = export_scene(twin, tmp_path / "scene")
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nbody == twin.model.nbody and model.ngeom == twin.model.ngeom
    assert np.allclose(model.pair_solref, twin.model.pair_solref)
    assert (tmp_path / "scene" / "date.obj").exists() and (tmp_path / "scene" / "date.png").exists()


def test_fruit_stiffness_follows_the_priors():
    soft = draw_fruit(sample_rng(0, 0), "Barhi", "Moistened")
    hard = draw_fruit(sample_rng(0, 0), "Barhi", "Dried")
    stiffness = {}
    for name, sample in (("soft", soft), ("hard", hard)):
        fruit = FruitBody(sample.width_m, sample.length_m, material_of([sample]))
        stiffness[name] = float(fruit.quasi_static_force_n(4e-4)[0])
    assert stiffness["hard"] > 1.5 * stiffness["soft"]
