"""Device geometry: trimesh bodies, mass properties, stiffness, and the `device` preset.

>>> from gyroviz.geometry import Geometry, build_meshes, design, device_params
>>> d = design()                       # default geometry and operating point
>>> d.f1, d.params.j3                  # drive frequency (Hz), Coriolis coefficient j3

Meshes are in metres, each in the frame it turns in (see `gyroviz.geometry.meshes`).
"""

import importlib

# Names -> submodule, imported on first use: `Geometry` alone (the 3D view's clearance check)
# must not pay for trimesh, which the meshes and mass properties need.
_WHERE = {
    **dict.fromkeys(("DeviceDesign", "design", "device_params"), "device"),
    **dict.fromkeys(("GEOMETRY_KEYS", "OPERATION_KEYS", "Geometry", "Operation", "load_toml", "to_toml"), "geometry"),
    **dict.fromkeys(("MassProperties", "body_mass", "mass_properties"), "mass"),
    **dict.fromkeys(("BODIES", "COLORS", "Part", "build_meshes", "build_parts", "export_glb", "load_glb"), "meshes"),
}


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(f"gyroviz.geometry.{_WHERE[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gyroviz.geometry' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])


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
