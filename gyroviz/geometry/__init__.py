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
    "Geometry", "Operation", "load_toml", "to_toml", "GEOMETRY_KEYS", "OPERATION_KEYS",
    "build_meshes", "build_parts", "export_glb", "load_glb", "Part", "BODIES", "COLORS", "MESH_UNIT",
    "MassProperties", "mass_properties", "body_mass",
    "DeviceDesign", "design", "device_params",
]
