"""Find the linear limit (LL), bioyield (y) and rupture (R) points of a noisy force-deformation curve.

Definitions after ASAE S368 / Mohsenin: LL ends the proportional regime, taken here as the point of steepest slope
before bioyield (beyond it the curve bends over); bioyield is the first point where deformation increases with no
increase, or a decrease, in force, found as the first significant local maximum; rupture is the peak that precedes
the steepest and largest drop after bioyield.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import find_peaks, savgol_filter

from v2f.errors import InputError
from v2f.io import read_csv_rows
from v2f.lab.compression import Curve

_MIN_SAMPLES = 25
_MIN_RELATIVE_DROP = 0.01


@dataclass(frozen=True)
class CurvePoint:
    index: int
    deformation_m: float
    force_n: float


@dataclass(frozen=True)
class CurvePoints:
    linear_limit: CurvePoint
    bioyield: CurvePoint
    rupture: CurvePoint | None
    noise_n: float  # estimated 1-sigma noise of the record


def _window(n: int, fraction: float, minimum: int) -> int:
    w = max(minimum, int(n * fraction))
    return w + 1 if w % 2 == 0 else w


def detect_points(curve: Curve, source: str = "curve") -> CurvePoints:
    """Detect LL, y and R; raises InputError naming `source` when the record has no bioyield point."""
    force = np.asarray(curve.force_n, float)
    deformation = np.asarray(curve.deformation_m, float)
    n = force.size
    if n < _MIN_SAMPLES:
        raise InputError(f"{source}: only {n} samples; a curve needs at least {_MIN_SAMPLES}")
    window = _window(n, 0.005, 7)
    smooth = savgol_filter(force, window, 2)
    noise = float(np.std(force - smooth)) * np.sqrt(window / (window - 3))
    peaks, props = find_peaks(smooth, prominence=2.5 * noise)
    # A peak counts when its drop is a visible share of its own height and it stands clear of the toe region.
    peaks = [
        int(p)
        for p, prominence in zip(peaks, props["prominences"], strict=True)
        if prominence >= _MIN_RELATIVE_DROP * smooth[p] and smooth[p] > 0.05 * float(np.max(smooth))
    ]
    if not peaks:
        raise InputError(f"{source}: no bioyield point (force never stops rising or dropping by more than noise)")
    # The drop after bioyield is sharp, and the smoothing pulls the peak early: refine it on a lightly filtered record.
    light = savgol_filter(force, 5, 2) if n >= 5 else force
    light_noise = float(np.std(force - light)) * np.sqrt(5.0 / 2.0) if n >= 5 else 0.0
    y = _refine_peak(light, int(peaks[0]), window, 2.0 * light_noise)
    slope = savgol_filter(force, _window(n, 0.03, 9), 2, deriv=1) / np.gradient(deformation)
    # The toe (first tenth of the bioyield force) is excluded: the filter's edge and seating make its slope unreliable.
    toe = int(np.argmax(smooth >= 0.1 * smooth[y]))
    ll = toe + int(np.argmax(slope[toe:y])) if y > toe else y
    rupture = None
    later = [p for p in peaks if p > y]
    if later:
        drops = [smooth[p] - smooth[p : min(n, p + 2 * window)].min() for p in later]
        r = _refine_peak(light, int(later[int(np.argmax(drops))]), window, 2.0 * light_noise)
        rupture = CurvePoint(r, float(deformation[r]), float(light[r]))
    return CurvePoints(
        linear_limit=CurvePoint(ll, float(deformation[ll]), float(smooth[ll])),
        bioyield=CurvePoint(y, float(deformation[y]), float(light[y])),
        rupture=rupture,
        noise_n=noise,
    )


def _refine_peak(signal: np.ndarray, index: int, window: int, tolerance: float) -> int:
    """The last point near `index` within `tolerance` of the local maximum: the kink where the drop begins.

    A bioyield peak is often a plateau ended by a sharp drop; the plateau's argmax wanders with the noise, its end
    does not.
    """
    lo, hi = max(0, index - window), min(signal.size, index + window + 1)
    local = signal[lo:hi]
    near = np.flatnonzero(local >= local.max() - tolerance)
    return lo + int(near[-1])


CURVE_COLUMNS = ("time_s", "force_N", "deformation_mm")


def read_curve_csv(path: Path) -> Curve:
    """Read a real or exported curve: CSV with columns time_s, force_N, deformation_mm."""
    rows = read_csv_rows(path, "curve CSV")
    if not rows:
        raise InputError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in CURVE_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; expected {', '.join(CURVE_COLUMNS)}")
    cols = [header.index(c) for c in CURVE_COLUMNS]
    values = np.empty((len(rows) - 1, 3))
    for line, row in enumerate(rows[1:], start=2):
        for j, c in enumerate(cols):
            cell = row[c].strip() if c < len(row) else ""
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f"{path}: line {line}, column {CURVE_COLUMNS[j]}: not a number ({cell!r})") from None
            if not np.isfinite(v):
                raise InputError(f"{path}: line {line}, column {CURVE_COLUMNS[j]}: not finite ({cell!r})")
            values[line - 2, j] = v
    if values.shape[0] == 0:
        raise InputError(f"{path}: no data rows")
    if np.any(np.diff(values[:, 0]) <= 0):
        raise InputError(f"{path}: column time_s must increase strictly")
    return Curve(values[:, 0], values[:, 2] / 1000.0, values[:, 1])


def write_curve_csv(curve: Curve, path: Path) -> None:
    from v2f.io import atomic_write_text

    lines = [",".join(CURVE_COLUMNS)]
    lines += [
        f"{t:.4f},{f:.5f},{d * 1000:.5f}"
        for t, f, d in zip(curve.time_s, curve.force_n, curve.deformation_m, strict=True)
    ]
    atomic_write_text(path, "\n".join(lines) + "\n")
