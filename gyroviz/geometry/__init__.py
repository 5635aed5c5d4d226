"""Device geometry: trimesh bodies, mass properties, stiffness, and the `device` preset.

>>> from gyroviz.geometry import Geometry, build_meshes, design, device_params
>>> d = design()                       # default geometry and operating point
>>> d.f1, d.params.j3                  # drive frequency (Hz), Coriolis coefficient j3

Meshes are in metres, each in the frame it turns in (see `gyroviz.geometry.meshes`).
"""

from gyroviz.geometry.device import DeviceDesign, design, device_params
from gyroviz.geometry.geometry import GEOMETRY_KEYS, OPERATION_KEYS, Geometry, Operation, load_toml, to_toml
from gyroviz.geometry.mass import MassProperties, body_mass, mass_properties
from gyroviz.geometry.meshes import BODIES, COLORS, Part, build_meshes, build_parts, export_glb, load_glb

MESH_UNIT = "m"

__all__ = [
    "BODIES",
    "COLORS",
    "GEOMETRY_KEYS",
    "MESH_UNIT",
    "OPERATION_KEYS",
    "DeviceDesign",
    "Geometry",
    "MassProperties",
    "Operation",
    "Part",
    "body_mass",
    "build_meshes",
    "build_parts",
    "design",
    "device_params",
    "export_glb",
    "load_glb",
    "load_toml",
    "mass_properties",
    "to_toml",
]
