"""The device's colours: one table for the meshes (baked into the shipped GLB files), the
Rerun viewer, the plots (drive = gimbal, sense = plate) and the movie.

The moving sensing element is orange and its gold proof mass yellow, the gimbal steel blue,
the fixed parts grey.
"""

from __future__ import annotations

#: RGBA 0-255 of each body (and of the proof mass, a part of the plate body)
BODY_RGBA: dict[str, tuple[int, int, int, int]] = {
    "substrate": (58, 60, 66, 255),
    "anchors": (112, 128, 144, 255),
    "gimbal": (70, 120, 190, 255),
    "plate": (235, 125, 30, 255),
    "proof_mass": (255, 200, 40, 255),
}

#: the same colours without alpha
BODY_RGB: dict[str, tuple[int, int, int]] = {name: (r, g, b) for name, (r, g, b, _) in BODY_RGBA.items()}
