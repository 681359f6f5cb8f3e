"""Typed configuration of the vision pipeline (TOML section [vision])."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class VisionConfig:
    segmenter: str = "classical"  # "classical" or "maskrcnn"
    score_threshold: float = 0.5
    nms_iou: float = 0.3  # instances overlapping more than this are merged into the best-scoring one
    min_area_px: int = 200
    multiple: str = "refuse"  # several dates in view: "refuse" or "measure" (each, largest first)
    # Classical segmenter: a date is saturated or dark against a light, grey table; shadows are grey.
    saturation_min: float = 0.22
    darkness_max: float = 0.28  # value below this is a date even when unsaturated (Ajwa)
    # Active contour: a snake that moves along the contour's normals to the strongest CLAHE edge.
    refine: bool = True
    band_px: float = 3.0  # the contour stays within this distance of the first mask's boundary
    edge_prior_px: float = 1.5  # width of the preference for edges near the first boundary
    contour_points: int = 180
    smoothing: float = 2.0  # Gaussian sigma (in contour points) of the offset regulariser
    clahe_clip: float = 2.0
    harmonics: int = 12  # Fourier terms kept when measuring the contour (0: measure it raw)
    temporal_weight: float = 0.5  # weight of the previous frame's contour in a video
    thickness_ratio: float = 0.92  # thickness / width prior, to place the silhouette plane below the top
    maskrcnn_weights: str = ""  # a trained checkpoint for the Mask R-CNN segmenter

    def __post_init__(self) -> None:
        from v2f.errors import InputError

        source = "vision"
        if self.segmenter not in ("classical", "maskrcnn"):
            raise InputError(f"{source}: segmenter must be 'classical' or 'maskrcnn', got {self.segmenter!r}")
        if self.multiple not in ("refuse", "measure"):
            raise InputError(f"{source}: multiple must be 'refuse' or 'measure', got {self.multiple!r}")
        if not 0 <= self.temporal_weight < 1:
            raise InputError(f"{source}: temporal_weight must lie in [0, 1)")
        if self.band_px <= 0 or self.contour_points < 16:
            raise InputError(f"{source}: band_px must be positive and contour_points at least 16")
