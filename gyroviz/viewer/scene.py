"""The static 3D scene: one mesh per body, logged once, and the colours shared with the plots.

The meshes are the GLB files shipped in `gyroviz.assets` (the modelled device, metres), read
with numpy in milliseconds; nothing is rebuilt per run.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from gyroviz.assets import body_parts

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
    """Body colours (RGB 0-255): the base colour of each shipped body's first part."""
    return {**COLORS, **{body: _rgb(parts[0].color) for body, parts in body_parts().items()}}


def _rgb(color) -> tuple[int, int, int]:
    return tuple(int(round(255 * c)) for c in color[:3])


def flat(name: str, vertices: np.ndarray, faces: np.ndarray, color) -> BodyMesh:
    """Unshared vertices with face normals, so boxes render with sharp edges."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return BodyMesh(name, tri.reshape(-1, 3).astype(np.float32), np.repeat(n, 3, axis=0).astype(np.float32),
                    tuple(color))


@functools.lru_cache(maxsize=1)
def device_meshes() -> tuple[dict[str, BodyMesh], str]:
    """Meshes per body (metres) and where they came from: the GLB files shipped in
    `gyroviz.assets`. A body made of several parts (plate and proof mass) keeps each part's
    colour as vertex colours."""
    out = {}
    for body, parts in body_parts().items():
        soups = [flat(p.name, p.vertices, p.faces, _rgb(p.color)) for p in parts]
        out[body] = BodyMesh(body, np.concatenate([m.positions for m in soups]),
                             np.concatenate([m.normals for m in soups]), soups[0].color,
                             np.concatenate([np.tile(np.array(m.color, np.uint8), (len(m.positions), 1))
                                             for m in soups]))
    return out, "gyroviz.assets"
