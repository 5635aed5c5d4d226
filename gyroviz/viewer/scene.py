"""The static 3D scene: one mesh per body, logged once, and the colours shared with the plots.

The meshes come from `gyroviz.geometry.build_meshes` (the modelled device, metres) when that
module is installed, else from simple boxes with the same layout: anchors on the drive axis x,
a square gimbal ring, the sensing plate inside it on the sense axis y.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

# RGB; the plots reuse the body colours (drive = gimbal, sense = plate)
COLORS: dict[str, tuple[int, int, int]] = {
    "substrate": (88, 94, 108),
    "anchors": (150, 156, 168),
    "gimbal": (66, 135, 245),
    "plate": (245, 166, 35),
}


@dataclass(frozen=True)
class BodyMesh:
    """Flat-shaded triangle soup of one body, in its own frame (metres)."""

    name: str
    positions: np.ndarray   # (3 m, 3) float32
    normals: np.ndarray     # (3 m, 3) float32
    color: tuple[int, int, int]
    vertex_colors: np.ndarray | None = None  # (3 m, 3) uint8, for bodies of several parts

    @property
    def size(self) -> float:
        """Largest extent (m)."""
        return float(np.ptp(self.positions, axis=0).max())


def body_colors() -> dict[str, tuple[int, int, int]]:
    """Body colours: the geometry module's `COLORS` when it exists, else the defaults here."""
    try:
        from gyroviz.geometry import COLORS as geo
    except ImportError:
        return dict(COLORS)
    out = dict(COLORS)
    for name, c in dict(geo).items():
        out[name] = tuple(int(round(v * 255)) if isinstance(v, float) and v <= 1 else int(v) for v in c[:3])
    return out


def flat(name: str, vertices: np.ndarray, faces: np.ndarray, color) -> BodyMesh:
    """Unshared vertices with face normals, so boxes render with sharp edges."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return BodyMesh(name, tri.reshape(-1, 3).astype(np.float32), np.repeat(n, 3, axis=0).astype(np.float32),
                    tuple(color))


def _box(extents, center=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    e = 0.5 * np.asarray(extents, float)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * e + center
    # outward-facing triangles of the 6 faces (corner index = 4 ix + 2 iy + iz)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return corners, faces


def _boxes(parts) -> tuple[np.ndarray, np.ndarray]:
    verts, faces = [], []
    for extents, center in parts:
        v, f = _box(extents, center)
        faces.append(f + 8 * len(verts))
        verts.append(v)
    return np.concatenate(verts), np.concatenate(faces)


def placeholder_meshes(colors=None) -> dict[str, BodyMesh]:
    """Boxes in the device's layout (metres): 2.4 mm substrate, 1.6 mm gimbal ring, 0.9 mm plate."""
    c = colors or body_colors()
    mm = 1e-3
    t = 0.03 * mm
    parts = {
        "substrate": [((2.6 * mm, 2.6 * mm, 0.05 * mm), (0, 0, -0.16 * mm))],
        "anchors": [((0.2 * mm, 0.24 * mm, 0.16 * mm), (s * 1.06 * mm, 0, -0.065 * mm)) for s in (-1, 1)]
        + [((0.16 * mm, 0.03 * mm, t), (s * 0.88 * mm, 0, 0)) for s in (-1, 1)],      # drive bars (x)
        "gimbal": [((1.6 * mm, 0.16 * mm, t), (0, s * 0.72 * mm, 0)) for s in (-1, 1)]
        + [((0.16 * mm, 1.28 * mm, t), (s * 0.72 * mm, 0, 0)) for s in (-1, 1)]
        + [((0.03 * mm, 0.2 * mm, t), (0, s * 0.54 * mm, 0)) for s in (-1, 1)],       # sense bars (y)
        "plate": [((0.9 * mm, 0.88 * mm, t), (0, 0, 0))],
    }
    return {name: flat(name, *_boxes(p), c[name]) for name, p in parts.items()}


@functools.lru_cache(maxsize=1)
def device_meshes() -> tuple[dict[str, BodyMesh], str]:
    """Meshes per body (metres) and where they came from ("gyroviz.geometry" or "placeholder
    boxes"). A body made of several parts (plate and proof mass) keeps each part's colour."""
    colors = body_colors()
    try:
        from gyroviz.geometry import COLORS as part_colors
        from gyroviz.geometry import build_parts
    except ImportError:
        return placeholder_meshes(colors), "placeholder boxes"
    bodies: dict[str, list] = {}
    for part in build_parts().values():
        bodies.setdefault(part.body, []).append(part)
    out = {}
    for body, parts in bodies.items():
        soups = [flat(p.name, p.mesh.vertices, p.mesh.faces, tuple(part_colors.get(p.name, colors.get(body)))[:3])
                 for p in parts]
        out[body] = BodyMesh(body, np.concatenate([m.positions for m in soups]),
                             np.concatenate([m.normals for m in soups]), colors.get(body, soups[0].color),
                             np.concatenate([np.tile(np.array(m.color, np.uint8), (len(m.positions), 1))
                                             for m in soups]))
    return out, "gyroviz.geometry"
