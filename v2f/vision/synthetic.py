"""Synthetic vision data from the twin: randomised scenes (cultivar, hydration, yaw, camera position, lights)
rendered with their ground truth, for `v2f vision eval` and Mask R-CNN training. The one module of `v2f.vision`
that imports the sim."""

from __future__ import annotations

import numpy as np

from v2f.lab.priors import CULTIVARS, HYDRATION_STATES
from v2f.robot.camera import Intrinsics
from v2f.sim.config import SceneConfig
from v2f.sim.render import StereoRenderer, camera_intrinsics
from v2f.sim.scene import Twin
from v2f.sim.snapshot import make_twin

EVAL_STREAM, TRAINING_STREAM = 0, 1  # separate seed streams: training renders never appear in an evaluation


def randomised_scene(index: int, seed: int, stream: int = EVAL_STREAM):
    """A randomised scene: cultivar, hydration, yaw, camera position and light intensities."""
    rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(stream, index)))
    cultivar, hydration = str(rng.choice(CULTIVARS)), str(rng.choice(HYDRATION_STATES))
    config = SceneConfig(camera_jitter_m=0.01, light_jitter=0.3)
    fruit_seed = int(rng.integers(0, 2**31))
    return make_twin(config, cultivar, hydration, fruit_seed, yaw_jitter_rad=np.radians(20.0))


def render_scene(twin: Twin) -> tuple[np.ndarray, np.ndarray, np.ndarray, Intrinsics]:
    """(left RGB, metric depth, ground-truth mask, intrinsics) of a twin scene."""
    with StereoRenderer(twin) as renderer:
        rgb, depth, truth = renderer.rgb(), renderer.depth(), renderer.mask()
    return rgb, depth, truth, Intrinsics.from_json(camera_intrinsics(twin))


def render_training_set(n_images: int, seed: int, scale: float, progress: bool = True):
    """(images, masks) from randomised twin scenes (the eval's randomisation, on its own seed stream)."""
    import cv2
    from tqdm import tqdm

    images, masks = [], []
    for index in tqdm(range(n_images), desc="rendering", disable=not progress):
        twin = randomised_scene(index, seed, TRAINING_STREAM)
        with StereoRenderer(twin) as renderer:
            rgb, mask = renderer.rgb(), renderer.mask()
        if scale != 1.0:
            size = (round(rgb.shape[1] * scale), round(rgb.shape[0] * scale))
            rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
            mask = cv2.resize(mask.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST).astype(bool)
        images.append(rgb)
        masks.append(mask)
    return images, masks
