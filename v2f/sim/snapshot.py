"""`v2f sim render` and `v2f sim export`: one settled scene to images with ground truth, or to a portable MJCF."""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path

import mujoco
import numpy as np

import v2f.sim  # noqa: F401  (GL backend first)
from v2f.io import atomic_write, atomic_write_json, atomic_write_text
from v2f.lab.priors import check_group
from v2f.lab.sampling import draw_fruit, sample_rng
from v2f.physics.geometry import paper_volume
from v2f.sim.config import SceneConfig
from v2f.sim.render import StereoRenderer, camera_intrinsics
from v2f.sim.scene import CAMERAS, Twin, place_date_on_stand

SETTLE_S = 0.3  # let the date come to rest on the stand before the picture


def make_twin(
    config: SceneConfig, cultivar: str, hydration: str, seed: int, yaw_jitter_rad: float = 0.0, smooth: bool = False
) -> Twin:
    """The scene for fruit 0 of `seed` in a (cultivar, hydration) group, settled on the pick stand."""
    check_group(cultivar, hydration)
    sample = draw_fruit(sample_rng(seed, 0), cultivar, hydration)
    if config.stiffness_scale != 1.0:
        sample = replace(sample, relaxed_modulus_pa=sample.relaxed_modulus_pa * config.stiffness_scale)
    rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(1,)))
    date = place_date_on_stand(sample, config, rng, yaw_jitter_rad=yaw_jitter_rad, smooth=smooth)
    twin = Twin(config, date, seed=seed)
    for _ in range(round(SETTLE_S / config.timestep_s)):
        mujoco.mj_step(twin.model, twin.data)
    return twin


def ground_truth(twin: Twin, seed: int) -> dict:
    """The fruit's geometry in the dataset's names and units, its pose and its hidden mechanics."""
    date, sample, ids = twin.date, twin.date.sample, twin.ids
    mesh = date.mesh
    area = mesh.projected_area_m2()
    cal = twin.calibration
    return {
        "seed": seed,
        "cultivar": sample.cultivar,
        "hydration": sample.hydration,
        "Y0_cm": mesh.width_m * 100,
        "Z0_cm": mesh.length_m * 100,
        "A0_cm2": area * 1e4,
        "V0_cm3": float(paper_volume(area, mesh.width_m)) * 1e6,
        "thickness_cm": mesh.thickness_m * 100,
        "mesh_volume_cm3": mesh.volume_m3() * 1e6,
        "mass_g": sample.mass_kg * 1e3,
        "position_m": twin.data.xpos[ids.date_body].tolist(),
        "quaternion_wxyz": twin.data.xquat[ids.date_body].tolist(),
        "length_axis_world": twin.data.xmat[ids.date_body].reshape(3, 3)[:, 0].tolist(),
        "relaxed_modulus_kPa": sample.relaxed_modulus_pa / 1e3,
        "poisson_ratio": sample.poisson_ratio,
        "bioyield_pressure_kPa": sample.bioyield_pressure_pa / 1e3,
        "contact_calibration": {
            "solref": cal.solref,
            "solimp": cal.solimp,
            "force_range_N": list(cal.force_range_n),
            "max_indentation_error": cal.max_indentation_error,
        },
    }


def _write_png(path: Path, image: np.ndarray) -> None:
    import cv2

    ok, buf = cv2.imencode(".png", image[:, :, ::-1] if image.ndim == 3 else image)
    if not ok:
        raise RuntimeError(f"PNG encoding failed for {path}")
    atomic_write(path, lambda tmp: tmp.write_bytes(buf.tobytes()))


def render_to_dir(twin: Twin, seed: int, out: Path) -> list[Path]:
    """Write rgb_left.png, rgb_right.png, depth.npy (left, m), mask.png (left), truth.json and intrinsics.json."""
    out.mkdir(parents=True, exist_ok=True)
    with StereoRenderer(twin) as renderer:
        left, right = (renderer.rgb(c) for c in CAMERAS)
        depth, mask = renderer.depth(CAMERAS[0]), renderer.mask(CAMERAS[0])
    if not mask.any():
        raise RuntimeError("the date is not visible from the left camera: check camera_position_m and camera_target_m")
    _write_png(out / "rgb_left.png", left)
    _write_png(out / "rgb_right.png", right)
    _write_png(out / "mask.png", mask.astype(np.uint8) * 255)
    atomic_write(out / "depth.npy", lambda tmp: np.save(tmp.open("wb"), depth))
    truth = ground_truth(twin, seed)
    truth["mask_pixels"] = int(mask.sum())
    atomic_write_json(out / "truth.json", truth)
    atomic_write_json(out / "intrinsics.json", camera_intrinsics(twin))
    return [
        out / n for n in ("rgb_left.png", "rgb_right.png", "depth.npy", "mask.png", "truth.json", "intrinsics.json")
    ]


def export_scene(twin: Twin, out: Path) -> Path:
    """Write scene.xml and its mesh and texture files; stock MuJoCo opens the result."""
    out.mkdir(parents=True, exist_ok=True)
    for name, payload in twin.assets.items():
        atomic_write(out / name, lambda tmp, payload=payload: tmp.write_bytes(payload))
    xml = twin.spec.to_xml()
    atomic_write_text(out / "scene.xml", xml)
    try:
        mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    except ValueError as exc:  # an export that does not load again is a bug, not a user mistake
        raise RuntimeError(f"exported scene does not compile: {exc}") from exc
    meta = {"assets": sorted(twin.assets), "mujoco": mujoco.__version__, "calibration": asdict(twin.calibration)}
    atomic_write_json(out / "scene.meta.json", meta)
    return out / "scene.xml"
