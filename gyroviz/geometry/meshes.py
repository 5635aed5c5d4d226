"""Watertight trimesh bodies of the device, each in the frame it turns in.

Bodies and the frames they are drawn in (O at the origin, z up, metres):

- ``substrate``: fixed in the substrate frame F0 (which turns by Omega_z t about z);
- ``anchors``: four anchors, the two clamp pads and the two outer torsion bars, fixed in F0
  (the outer bars twist about their own axis x, which a rigid drawing cannot show; their
  section is so small that the mismatch at the frame is invisible);
- ``gimbal``: the frame and the two inner torsion bars, in F1 (turns by phi about x);
- ``plate``: the sensing plate and the gold proof mass, in F (turns by theta about y1).

Solids are unions/differences of boxes through manifold3d, so every part is a closed
2-manifold with outward normals.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import cast

import trimesh

from gyroviz.files import replacing
from gyroviz.geometry.geometry import Geometry
from gyroviz.palette import BODY_RGBA

UM = 1e-6  # meshes are built in um and stored in metres (glTF's unit)

#: RGBA colours of the parts; the plate's orange and the proof mass's gold are the warm
#: colours of the moving sensing element, the gimbal is steel blue, fixed parts are grey.
COLORS: dict[str, tuple[int, int, int, int]] = BODY_RGBA

#: body -> parts drawn in its frame
BODIES: dict[str, tuple[str, ...]] = {
    "substrate": ("substrate",),
    "anchors": ("anchors",),
    "gimbal": ("gimbal",),
    "plate": ("plate", "proof_mass"),
}


@dataclass(frozen=True)
class Part:
    """One solid of one material: `mesh` in metres, in the frame of `body`."""

    name: str
    body: str
    material: str
    mesh: trimesh.Trimesh


def _box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> trimesh.Trimesh:
    extents = (x1 - x0, y1 - y0, z1 - z0)
    centre = ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2)
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(centre))


def _sym_box(sx: float, sy: float, z0: float, z1: float) -> trimesh.Trimesh:
    return _box(-sx / 2, sx / 2, -sy / 2, sy / 2, z0, z1)


def _union(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    return trimesh.boolean.union(meshes, engine="manifold")


def _difference(a: trimesh.Trimesh, b: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.difference([a, b], engine="manifold")


def _substrate(g: Geometry) -> trimesh.Trimesh:
    top = g.substrate_top
    half_x = g.pad_x0 + g.anchor_size + g.substrate_margin
    half_y = max(g.pad_y, g.frame_outer_y) / 2 + g.substrate_margin
    slab = _box(-half_x, half_x, -half_y, half_y, top - g.substrate_thickness, top)
    if g.pit_depth > 0:
        slab = _difference(slab, _sym_box(g.pit_x, g.pit_y, top - g.pit_depth, top + 1.0))
    return slab


def _anchors(g: Geometry) -> trimesh.Trimesh:
    h = g.thickness / 2
    solids = []
    for s in (-1.0, 1.0):
        x0, x1 = sorted((s * g.pad_x0, s * (g.pad_x0 + g.anchor_size)))
        solids.append(_box(x0, x1, -g.pad_y / 2, g.pad_y / 2, -h, h))
        for yc in (-g.anchor_spacing / 2, g.anchor_spacing / 2):
            # posts run up through the pad so the union has no coplanar seam
            solids.append(_box(x0, x1, yc - g.anchor_size / 2, yc + g.anchor_size / 2, g.substrate_top, h))
        # the outer bar reaches into the pad by half its length for a clean union
        b0, b1 = sorted((s * g.frame_outer_x / 2, s * (g.pad_x0 + g.anchor_size / 2)))
        solids.append(_box(b0, b1, -g.outer_bar_width / 2, g.outer_bar_width / 2, -h, h))
    return _union(solids)


def rectangular_frame(outer_x: float, outer_y: float, inner_x: float, inner_y: float,
                      thickness: float) -> trimesh.Trimesh:
    """A closed rectangular frame centred on the origin (one body of genus 1), any unit."""
    h = thickness / 2
    return _difference(_sym_box(outer_x, outer_y, -h, h),
                       _sym_box(inner_x, inner_y, -h - thickness, h + thickness))


def _gimbal(g: Geometry) -> trimesh.Trimesh:
    h = g.thickness / 2
    frame = rectangular_frame(g.frame_outer_x, g.frame_outer_y, g.frame_inner_x, g.frame_inner_y, g.thickness)
    w = g.inner_bar_width / 2
    # the bars run from the plate's edge into the middle of the frame's sides
    y0, y1 = g.plate_y / 2, g.frame_inner_y / 2 + g.frame_width / 2
    bars = [_box(-w, w, y0, y1, -h, h), _box(-w, w, -y1, -y0, -h, h)]
    return _union([frame, *bars])


def _plate(g: Geometry) -> trimesh.Trimesh:
    h = g.thickness / 2
    plate = _sym_box(g.plate_x, g.plate_y, -h, h)
    if g.has_proof_mass:
        plate = _difference(plate, _sym_box(g.proof_mass_x, g.proof_mass_y, -h - 1.0, h + 1.0))
    return plate


def _proof_mass(g: Geometry) -> trimesh.Trimesh:
    H = g.proof_mass_height / 2
    return _sym_box(g.proof_mass_x, g.proof_mass_y, -H, H)


def build_parts(geometry: Geometry | None = None) -> dict[str, Part]:
    """Every solid of the device by name (substrate, anchors, gimbal, plate, proof_mass)."""
    g = geometry if geometry is not None else Geometry()
    made = {
        "substrate": ("substrate", "silicon", _substrate(g)),
        "anchors": ("anchors", "silicon", _anchors(g)),
        "gimbal": ("gimbal", "silicon", _gimbal(g)),
        "plate": ("plate", "silicon", _plate(g)),
    }
    if g.has_proof_mass:
        made["proof_mass"] = ("plate", "gold", _proof_mass(g))
    parts = {}
    for name, (body, material, mesh) in made.items():
        mesh.apply_scale(UM)
        mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=COLORS[name])
        parts[name] = Part(name, body, material, mesh)
    return parts


def build_meshes(geometry: Geometry | None = None) -> dict[str, trimesh.Trimesh]:
    """One coloured, watertight mesh per body: "substrate", "anchors", "gimbal", "plate".

    Metres, each in the frame it turns in (see the module docstring). The plate body holds the
    plate and the proof mass as two closed shells, coloured apart (COLORS).
    """
    parts = build_parts(geometry)
    meshes: dict[str, trimesh.Trimesh] = {}
    for body, names in BODIES.items():
        members = [parts[n].mesh for n in names if n in parts]
        meshes[body] = members[0].copy() if len(members) == 1 else cast(trimesh.Trimesh, trimesh.util.concatenate(members))
    return meshes


def _glb_mesh(part: Part) -> trimesh.Trimesh:
    mesh = trimesh.Trimesh(part.mesh.vertices, part.mesh.faces, process=False)
    r, g, b, a = (c / 255.0 for c in COLORS[part.name])
    metal = part.material == "gold"
    mesh.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        name=part.name, baseColorFactor=[r, g, b, a], metallicFactor=0.8 if metal else 0.1,
        roughnessFactor=0.35 if metal else 0.6))
    return mesh


def glb_bytes(parts: dict[str, Part], body: str) -> bytes:
    """The GLB of one body: one node per part, named after it, with a PBR colour."""
    scene = trimesh.Scene()
    for name in BODIES[body]:
        if name in parts:
            scene.add_geometry(_glb_mesh(parts[name]), node_name=name, geom_name=name)
    return scene.export(file_type="glb")


def export_glb(out_dir: str | Path, geometry: Geometry | None = None) -> dict[str, Path]:
    """Write `{substrate,anchors,gimbal,plate}.glb` into `out_dir`; returns body -> path.

    Each file is written to a temporary name and renamed when complete.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    parts = build_parts(geometry)
    paths = {}
    for body in BODIES:
        path = out / f"{body}.glb"
        with replacing(path) as part:
            part.write_bytes(glb_bytes(parts, body))
        paths[body] = path
    return paths


def load_glb(path: str | Path) -> dict[str, trimesh.Trimesh]:
    """The parts (node name -> mesh, metres) of a body's GLB file."""
    scene = cast(trimesh.Scene, trimesh.load(str(path), force="scene", process=False))
    return {name: scene.geometry[geom].copy().apply_transform(scene.graph[name][0])
            for name in scene.graph.nodes_geometry
            for geom in [scene.graph[name][1]]}
