"""The meshes shipped with gyroviz: one GLB file per body of the default device.

These files are package data (read through `importlib.resources`, so they work from a wheel,
a zip or a source tree) and the one mesh source of the viewer and the recorder. They are what
`gyroviz mesh --out gyroviz/assets` writes for the default geometry; a test checks they are
current. Units: metres, z up, the common centre O at the origin, each body in the frame it
turns in (substrate and anchors fixed, gimbal about x, plate about the gimbal's y).
"""

from __future__ import annotations

import functools
from importlib import resources

from gyroviz.assets.glb import GlbError, GlbPart, read_glb

#: the bodies, in drawing order; each is ``<body>.glb`` in this package
BODIES: tuple[str, ...] = ("substrate", "anchors", "gimbal", "plate")


@functools.lru_cache(maxsize=1)
def glb_files() -> dict[str, bytes]:
    """GLB bytes of each shipped body (``substrate``, ``anchors``, ``gimbal``, ``plate``)."""
    root = resources.files(__name__)
    return {body: (root / f"{body}.glb").read_bytes() for body in BODIES}


@functools.lru_cache(maxsize=1)
def body_parts() -> dict[str, tuple[GlbPart, ...]]:
    """The parts of each shipped body (the plate body holds the plate and the proof mass)."""
    return {body: tuple(read_glb(data)) for body, data in glb_files().items()}


__all__ = ["BODIES", "GlbError", "GlbPart", "body_parts", "glb_files", "read_glb"]
