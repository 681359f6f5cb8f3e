"""Procedural date bodies: a tapered, wrinkled prolate spheroid with a cultivar texture, as an OBJ mesh and a PNG.

The fruit frame has x along the length (stem end at +x), y across the width (the pinch axis) and z up; the mesh's
y extent is exactly Y0 and its x extent exactly Z0, so the ground truth is the mesh's own geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_RINGS = 64  # along the length
N_SEGMENTS = 96  # around
TEXTURE_SHAPE = (256, 512)  # (along the length, around)


@dataclass(frozen=True)
class DateAppearance:
    """Shape and colour of a cultivar (assumptions from photographs: colours as linear RGB in 0-1)."""

    taper: float  # > 0 narrows the tip (-x end)
    wrinkle_amplitude: float  # relative radial amplitude of the wrinkles
    wrinkle_frequency: float  # wrinkles around the circumference
    fullness: float  # exponent of the profile sin(u)^p: below 1 gives the fuller shoulders of a date
    flatten: float  # thickness over width
    bend: float  # sag of the axis, as a fraction of the width
    base_rgb: tuple[float, float, float]
    tip_rgb: tuple[float, float, float]  # colour towards the tip: two-tone when it differs from the base
    two_tone_position: float  # where along the length the colour changes, 0 = stem end, 1 = tip
    specular: float
    shininess: float


APPEARANCES: dict[str, DateAppearance] = {
    # Ajwa: small, near black, finely wrinkled, matte.
    "Ajwa": DateAppearance(
        taper=0.08,
        wrinkle_amplitude=0.045,
        wrinkle_frequency=16.0,
        fullness=0.9,
        flatten=0.92,
        bend=0.04,
        base_rgb=(0.040, 0.024, 0.018),
        tip_rgb=(0.050, 0.030, 0.022),
        two_tone_position=0.5,
        specular=0.25,
        shininess=0.35,
    ),
    # Barhi: round, amber to yellow-brown, smooth and glossy.
    "Barhi": DateAppearance(
        taper=0.05,
        wrinkle_amplitude=0.008,
        wrinkle_frequency=6.0,
        fullness=0.85,
        flatten=0.95,
        bend=0.02,
        base_rgb=(0.66, 0.40, 0.10),
        tip_rgb=(0.55, 0.30, 0.07),
        two_tone_position=0.5,
        specular=0.55,
        shininess=0.7,
    ),
    # Sagai: long, two-tone, a dark reddish-brown base and a dry, light golden tip.
    "Sagai": DateAppearance(
        taper=0.14,
        wrinkle_amplitude=0.020,
        wrinkle_frequency=10.0,
        fullness=0.8,
        flatten=0.90,
        bend=0.06,
        base_rgb=(0.20, 0.075, 0.03),
        tip_rgb=(0.78, 0.56, 0.28),
        two_tone_position=0.55,
        specular=0.3,
        shininess=0.4,
    ),
}


@dataclass
class DateMesh:
    vertices: np.ndarray  # (n, 3) m, fruit frame
    texcoords: np.ndarray  # (n, 2)
    faces: np.ndarray  # (m, 3) int
    texture: np.ndarray  # (h, w, 3) uint8, sRGB

    def to_obj(self) -> bytes:
        lines = ["# V2F procedural date"]
        lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in self.vertices]
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in self.texcoords]
        lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in self.faces + 1]
        return ("\n".join(lines) + "\n").encode()

    def texture_png(self) -> bytes:
        import cv2

        ok, buf = cv2.imencode(".png", self.texture[:, :, ::-1])
        if not ok:
            raise RuntimeError("PNG encoding failed")
        return buf.tobytes()

    @property
    def length_m(self) -> float:
        return float(np.ptp(self.vertices[:, 0]))

    @property
    def width_m(self) -> float:
        return float(np.ptp(self.vertices[:, 1]))

    @property
    def thickness_m(self) -> float:
        return float(np.ptp(self.vertices[:, 2]))

    def projected_area_m2(self) -> float:
        """Area of the silhouette seen from above (the xy-plane): each ring has one x, so integrate its y span."""
        grid = self.vertices[: N_RINGS * (N_SEGMENTS + 1)].reshape(N_RINGS, N_SEGMENTS + 1, 3)
        x = grid[:, 0, 0]
        span = grid[:, :, 1].max(axis=1) - grid[:, :, 1].min(axis=1)
        return float(abs(np.trapezoid(span, x)))

    def to_trimesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def volume_m3(self) -> float:
        return float(abs(self.to_trimesh().volume))


def _wrinkle_field(rng: np.random.Generator, frequency: float, n_terms: int = 8):
    """A smooth random field W(s, phi) in about [-1, 1] over s in [0, 1] along the length and phi around."""
    k_phi = rng.integers(max(2, int(frequency * 0.6)), int(frequency * 1.4) + 1, n_terms)
    k_s = rng.uniform(0.5, 3.0, n_terms)
    phase = rng.uniform(0, 2 * np.pi, (n_terms, 2))
    weight = rng.uniform(0.5, 1.0, n_terms)
    weight /= weight.sum()

    def field(s: np.ndarray, phi: np.ndarray) -> np.ndarray:
        total = np.zeros(np.broadcast(s, phi).shape)
        for k in range(n_terms):
            total += weight[k] * np.sin(k_phi[k] * phi + phase[k, 0] + 2.5 * np.sin(np.pi * k_s[k] * s + phase[k, 1]))
        return total

    return field


def make_date_mesh(
    width_m: float, length_m: float, appearance: DateAppearance, rng: np.random.Generator, smooth: bool = False
) -> DateMesh:
    """A date of width Y0 and length Z0. `smooth=True` gives the plain spheroid (no taper, wrinkles, bend)."""
    taper = 0.0 if smooth else appearance.taper * rng.uniform(0.7, 1.3)
    amplitude = 0.0 if smooth else appearance.wrinkle_amplitude * rng.uniform(0.7, 1.3)
    flatten = 1.0 if smooth else appearance.flatten
    fullness = 1.0 if smooth else appearance.fullness
    bend = 0.0 if smooth else appearance.bend * rng.uniform(-1.0, 1.0)
    wrinkles = _wrinkle_field(rng, appearance.wrinkle_frequency)
    u = np.linspace(0.0, np.pi, N_RINGS)
    phi = np.linspace(0.0, 2 * np.pi, N_SEGMENTS + 1)
    uu, pp = np.meshgrid(u, phi, indexing="ij")
    s = uu / np.pi
    radius = np.sin(uu) ** fullness * (1.0 + taper * np.cos(uu)) * (1.0 + amplitude * wrinkles(s, pp))
    x = np.cos(uu)
    y = radius * np.cos(pp)
    z = radius * np.sin(pp) * flatten + bend * (1.0 - x**2)
    # Scale to the exact extents: x to Z0, y to Y0, z with the same factor as y.
    y_scale = width_m / np.ptp(y)
    x = (x - 0.5 * (x.max() + x.min())) * length_m / np.ptp(x)
    y = (y - 0.5 * (y.max() + y.min())) * y_scale
    z = z * y_scale
    z = z - 0.5 * (z.max() + z.min())
    grid = np.stack([x, y, z], axis=-1)
    vertices = grid.reshape(-1, 3)
    texcoords = np.stack([pp / (2 * np.pi), 1.0 - s], axis=-1).reshape(-1, 2)
    faces = []
    cols = N_SEGMENTS + 1
    for i in range(N_RINGS - 1):
        for j in range(N_SEGMENTS):
            a, b, c, d = i * cols + j, i * cols + j + 1, (i + 1) * cols + j, (i + 1) * cols + j + 1
            if i > 0:
                faces.append((a, c, b))
            if i < N_RINGS - 2:
                faces.append((b, c, d))
    faces = np.array(faces, dtype=np.int64)
    # Orient outward: the signed volume must be positive.
    import trimesh

    if trimesh.Trimesh(vertices, faces, process=False).volume < 0:
        faces = faces[:, ::-1]
    texture = _texture(appearance, wrinkles, amplitude, rng)
    return DateMesh(vertices, texcoords, faces, texture)


def _texture(appearance: DateAppearance, wrinkles, amplitude: float, rng: np.random.Generator) -> np.ndarray:
    h, w = TEXTURE_SHAPE
    s = np.linspace(0.0, 1.0, h)[:, None] * np.ones((1, w))
    phi = np.linspace(0.0, 2 * np.pi, w)[None, :] * np.ones((h, 1))
    # Two-tone blend along the length, with a soft, slightly ragged border.
    border = appearance.two_tone_position + 0.04 * np.sin(3 * phi + rng.uniform(0, 6.3))
    blend = 1.0 / (1.0 + np.exp(-(s - border) / 0.05))
    base, tip = np.array(appearance.base_rgb), np.array(appearance.tip_rgb)
    rgb = base[None, None] * (1 - blend[..., None]) + tip[None, None] * blend[..., None]
    # Wrinkle valleys are darker; a fine mottle breaks up the flat colour.
    shade = 1.0 + 10.0 * amplitude * wrinkles(s, phi) + 0.06 * rng.standard_normal((h, w))
    rgb = rgb * np.clip(shade, 0.5, 1.5)[..., None]
    # The calyx scar at the stem end: a lighter, drier ring.
    stem = np.exp(-(((s - 0.02) / 0.03) ** 2))[..., None]
    rgb = rgb * (1 - 0.6 * stem) + np.array([0.55, 0.42, 0.25]) * 0.6 * stem
    srgb = np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * np.clip(rgb, 0, 1) ** (1 / 2.4) - 0.055)
    return (np.clip(srgb, 0, 1) * 255).astype(np.uint8)


def flatten_contacts(mesh: DateMesh, set_per_side_m: float) -> DateMesh:
    """The date after a pinch across its width left a residual set per side: flat patches where the pads pressed."""
    if set_per_side_m <= 0:
        return mesh
    vertices = mesh.vertices.copy()
    limit = 0.5 * np.ptp(vertices[:, 1]) - set_per_side_m
    vertices[:, 1] = np.clip(vertices[:, 1], -limit, limit)
    return DateMesh(vertices, mesh.texcoords, mesh.faces, mesh.texture)
