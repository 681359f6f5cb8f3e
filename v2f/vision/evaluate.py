"""`v2f vision eval`: fresh twin renders with random cultivar, pose, lighting and camera jitter, scored against the
renderer's ground truth, for each segmenter with and without the active-contour refinement."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pandas as pd

from v2f.errors import InputError
from v2f.vision.config import VisionConfig
from v2f.vision.contour import contour_mask
from v2f.vision.pipeline import measure_frame
from v2f.vision.segment import Segmenter, mask_iou
from v2f.vision.synthetic import randomised_scene, render_scene


def boundary_f_score(predicted: np.ndarray, truth: np.ndarray, tolerance_px: float = 1.0) -> float:
    """F-measure of boundary pixels matched within `tolerance_px` (Martin et al.'s boundary F-score)."""
    import cv2

    def boundary(mask: np.ndarray) -> np.ndarray:
        m = mask.astype(np.uint8)
        return (m - cv2.erode(m, np.ones((3, 3), np.uint8))).astype(bool)

    bp, bt = boundary(predicted), boundary(truth)
    if not bp.any() or not bt.any():
        return 0.0
    dist_to_truth = cv2.distanceTransform((~bt).astype(np.uint8), cv2.DIST_L2, 3)
    dist_to_pred = cv2.distanceTransform((~bp).astype(np.uint8), cv2.DIST_L2, 3)
    precision = float((dist_to_truth[bp] <= tolerance_px).mean())
    recall = float((dist_to_pred[bt] <= tolerance_px).mean())
    return 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)


def evaluate_vision(
    n: int, seed: int, config: VisionConfig, segmenters: dict[str, Segmenter], progress: bool = True
) -> pd.DataFrame:
    """One row per (scene, segmenter, refinement) with IoU, boundary F, errors and latency."""
    from tqdm import tqdm

    rows = []
    for index in tqdm(range(n), desc="vision eval", disable=not progress):
        twin = randomised_scene(index, seed)
        rgb, depth, truth, intrinsics = render_scene(twin)
        mesh = twin.date.mesh
        for name, segmenter in segmenters.items():
            for refine in (False, True):
                cfg = replace(config, refine=refine)
                start = time.perf_counter()
                try:
                    detection = measure_frame(rgb, depth, intrinsics, cfg, segmenter)[0]
                except InputError:
                    rows.append(
                        {
                            "scene": index,
                            "cultivar": twin.date.sample.cultivar,
                            "segmenter": name,
                            "refined": refine,
                            "detected": False,
                        }
                    )
                    continue
                latency = time.perf_counter() - start
                m = detection.measurement
                predicted = contour_mask(detection.contour, truth.shape)
                rows.append(
                    {
                        "scene": index,
                        "cultivar": twin.date.sample.cultivar,
                        "hydration": twin.date.sample.hydration,
                        "segmenter": name,
                        "refined": refine,
                        "detected": True,
                        "iou": mask_iou(predicted, truth),
                        "boundary_f": boundary_f_score(predicted, truth),
                        "Y0_error_mm": (m.Y0_cm - mesh.width_m * 100) * 10,
                        "Z0_error_mm": (m.Z0_cm - mesh.length_m * 100) * 10,
                        "A0_error_pct": (m.A0_cm2 / (mesh.projected_area_m2() * 1e4) - 1) * 100,
                        "latency_ms": latency * 1e3,
                    }
                )
    return pd.DataFrame(rows)


def summarise(frame: pd.DataFrame) -> pd.DataFrame:
    """Per segmenter, refinement and cultivar (and all): detection rate, mean IoU and boundary F, median errors."""
    detected = frame[frame.detected]
    parts = []
    for cultivar, part in [("all", detected), *detected.groupby("cultivar")]:
        g = part.groupby(["segmenter", "refined"])
        parts.append(
            pd.DataFrame(
                {
                    "cultivar": cultivar,
                    "n": g.size(),
                    "iou_mean": g.iou.mean(),
                    "boundary_f_mean": g.boundary_f.mean(),
                    "Y0_abs_error_mm_median": g.Y0_error_mm.apply(lambda s: s.abs().median()),
                    "Z0_abs_error_mm_median": g.Z0_error_mm.apply(lambda s: s.abs().median()),
                    "A0_abs_error_pct_median": g.A0_error_pct.apply(lambda s: s.abs().median()),
                    "latency_ms_median": g.latency_ms.median(),
                }
            )
        )
    table = pd.concat(parts).reset_index()
    rate = frame.groupby(["segmenter", "refined"]).detected.mean().rename("detection_rate").reset_index()
    return table.merge(rate, on=["segmenter", "refined"])
