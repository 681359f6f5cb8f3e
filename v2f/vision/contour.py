"""Active-contour refinement of a segmenter's mask.

A snake of N points starts on the mask's boundary and moves each point along its normal to the strongest edge of
the CLAHE-equalised grayscale image (sub-pixel, by a parabola through the gradient peak). Offsets are regularised by
circular smoothing weighted by edge strength, stay within `band_px` of the first mask, and, in a video, are blended
with the previous frame's contour (temporal consistency).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from matplotlib.path import Path
from scipy.ndimage import correlate1d, map_coordinates

from v2f.vision.config import VisionConfig


def mask_contour(mask: np.ndarray, n_points: int, upsample: int = 4) -> np.ndarray:
    """The outer boundary of the largest region as n points (x, y) equally spaced by arc length.

    The boundary is the 0.5 level of the bilinearly interpolated mask (traced on an `upsample`-times finer grid),
    which runs midway between inside and outside pixel centres whatever the edge's direction.
    """
    region = mask.astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(region, connectivity=8)
    if count < 2:
        raise ValueError("empty mask")
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    x, y, w, h = stats[largest, :4]
    pad = 2
    crop = np.pad((labels[y : y + h, x : x + w] == largest).astype(np.float32), pad)
    fine = cv2.resize(crop, None, fx=upsample, fy=upsample, interpolation=cv2.INTER_LINEAR)
    contours, _ = cv2.findContours((fine >= 0.5).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    points = max(contours, key=cv2.contourArea)[:, 0, :].astype(float)
    # Fine-grid index -> coarse pixel coordinates (OpenCV's resize aligns pixel centres at (i + 0.5) / f - 0.5).
    points = (points + 0.5) / upsample - 0.5 + np.array([x - pad, y - pad])
    return _resample(points, n_points)


def _resample(points: np.ndarray, n: int) -> np.ndarray:
    closed = np.vstack([points, points[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    s = np.linspace(0.0, arc[-1], n, endpoint=False)
    return np.stack([np.interp(s, arc, closed[:, 0]), np.interp(s, arc, closed[:, 1])], axis=1)


def _normals(points: np.ndarray) -> np.ndarray:
    """Outward unit normals of a closed polygon (either orientation)."""
    tangent = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0)
    normal = np.stack([tangent[:, 1], -tangent[:, 0]], axis=1)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    if polygon_area(points) < 0:  # keep them pointing outward
        normal = -normal
    return normal


def polygon_area(points: np.ndarray) -> float:
    """Signed shoelace area (positive when counter-clockwise in x-right, y-up axes)."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * math.fsum(x * np.roll(y, -1) - y * np.roll(x, -1))


def circular_gaussian_smooth(values: np.ndarray, sigma: float, truncate: float = 4.0) -> np.ndarray:
    """A Gaussian filter on a closed curve's samples (scipy's gaussian_filter1d, mode "wrap"), its weights from libm
    and a correctly rounded sum: the same bits under every numpy SIMD dispatch."""
    radius = int(truncate * sigma + 0.5)
    weights = [math.exp(-0.5 * (k / sigma) ** 2) for k in range(-radius, radius + 1)]
    total = math.fsum(weights)
    return correlate1d(np.asarray(values, float), np.array([w / total for w in weights]), mode="wrap")


def equalised_gray(rgb: np.ndarray, clip: float) -> np.ndarray:
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    clahe = cv2.createCLAHE(clipLimit=clip, tileGridSize=(8, 8))
    return cv2.GaussianBlur(clahe.apply(gray), (0, 0), 0.8).astype(np.float32)


def _offsets_to(points: np.ndarray, normals: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Signed offset along each normal to the nearest point of another contour (the previous frame's)."""
    delta = other[None, :, :] - points[:, None, :]
    nearest = np.argmin(np.linalg.norm(delta, axis=2), axis=1)
    return np.einsum("ij,ij->i", delta[np.arange(len(points)), nearest], normals)


def refine_contour(
    rgb: np.ndarray, mask: np.ndarray, config: VisionConfig, previous: np.ndarray | None = None
) -> np.ndarray:
    """Refined contour (n, 2) in pixel coordinates (x right, y down; integer values at pixel centres)."""
    start = mask_contour(mask, config.contour_points)
    normals = _normals(start)
    image = equalised_gray(rgb, config.clahe_clip)
    step = 0.25
    t = np.arange(-config.band_px, config.band_px + step / 2, step)
    samples_x = start[:, 0:1] + normals[:, 0:1] * t[None, :]
    samples_y = start[:, 1:2] + normals[:, 1:2] * t[None, :]
    profile = map_coordinates(image, [samples_y, samples_x], order=1, mode="nearest")
    gradient = np.abs(np.gradient(profile, step, axis=1))
    # Prefer edges near the segmenter's boundary: a neighbouring edge (the stand, a shadow) must be much stronger.
    gradient = gradient * np.array([math.exp(-0.5 * (v / config.edge_prior_px) ** 2) for v in t])[None, :]
    peak = np.argmax(gradient, axis=1)
    inner = np.clip(peak, 1, len(t) - 2)
    rows = np.arange(len(peak))
    g0, g1, g2 = (gradient[rows, inner + k] for k in (-1, 0, 1))
    denominator = g0 - 2 * g1 + g2
    safe = np.where(np.abs(denominator) > 1e-9, denominator, 1.0)
    sub = np.where(np.abs(denominator) > 1e-9, 0.5 * (g0 - g2) / safe, 0.0)
    offset = t[inner] + np.clip(sub, -1.0, 1.0) * step
    strength = gradient.max(axis=1)
    weight = strength / max(float(np.median(strength)), 1e-6)
    weight = np.clip(weight, 0.0, 1.0)
    # Edge-weighted circular smoothing: weak edges borrow from their neighbours.
    smooth = circular_gaussian_smooth(offset * weight, config.smoothing)
    norm = circular_gaussian_smooth(weight, config.smoothing)
    offset = np.where(norm > 1e-6, smooth / np.maximum(norm, 1e-6), 0.0)
    if previous is not None and config.temporal_weight > 0:
        prior = _offsets_to(start, normals, previous)
        offset = (1 - config.temporal_weight) * offset + config.temporal_weight * prior
    offset = np.clip(offset, -config.band_px, config.band_px)
    return start + normals * offset[:, None]


def fourier_smooth(contour: np.ndarray, harmonics: int) -> np.ndarray:
    """The closed contour low-passed to its first `harmonics` Fourier terms: sub-pixel noise averages out, so
    extents (max - min) are not biased outward by the noisiest point."""
    z = contour[:, 0] + 1j * contour[:, 1]
    spectrum = np.fft.fft(z)
    keep = np.zeros_like(spectrum)
    keep[: harmonics + 1] = spectrum[: harmonics + 1]
    keep[-harmonics:] = spectrum[-harmonics:]
    smooth = np.fft.ifft(keep)
    return np.stack([smooth.real, smooth.imag], axis=1)


def contour_mask(contour: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Pixels whose centres lie inside the contour."""
    mask = np.zeros(shape, bool)
    x0, y0 = np.maximum(np.floor(contour.min(axis=0)).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(contour.max(axis=0)).astype(int) + 1, [shape[1], shape[0]])
    ys, xs = np.mgrid[y0:y1, x0:x1]
    inside = Path(contour).contains_points(np.stack([xs.ravel(), ys.ravel()], axis=1))
    mask[y0:y1, x0:x1] = inside.reshape(ys.shape)
    return mask
