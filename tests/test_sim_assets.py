"""The shipped MJCF in sim/assets/twin is what the factories build today."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from v2f.sim.config import SceneConfig
from v2f.sim.snapshot import make_twin

ASSETS = Path(__file__).resolve().parents[1] / "sim" / "assets" / "twin"


def _names(model, kind, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, kind, i) or "" for i in range(count)]


def test_shipped_scene_matches_the_factories():
    shipped = mujoco.MjModel.from_xml_path(str(ASSETS / "scene.xml"))
    built = make_twin(SceneConfig(), "Ajwa", "Normal", 0).model
    obj = mujoco.mjtObj
    assert _names(shipped, obj.mjOBJ_BODY, shipped.nbody) == _names(built, obj.mjOBJ_BODY, built.nbody)
    assert _names(shipped, obj.mjOBJ_JOINT, shipped.njnt) == _names(built, obj.mjOBJ_JOINT, built.njnt)
    assert _names(shipped, obj.mjOBJ_GEOM, shipped.ngeom) == _names(built, obj.mjOBJ_GEOM, built.ngeom)
    arrays = ["body_pos", "body_mass", "jnt_range", "geom_size", "actuator_gainprm"]
    for field in [*arrays, "cam_intrinsic"]:
        assert np.allclose(getattr(shipped, field), getattr(built, field), rtol=1e-5, atol=1e-7), field
    # The contact calibration is rounded to the six digits the MJCF keeps, the same on every CPU: exactly equal.
    for field in ("pair_solref", "pair_solimp"):
        assert np.array_equal(getattr(shipped, field), getattr(built, field)), field
    assert shipped.mesh_vertnum[0] == built.mesh_vertnum[0]
