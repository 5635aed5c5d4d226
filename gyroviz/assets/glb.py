"""A small reader for the binary glTF (GLB) files that `gyroviz mesh` writes.

It reads what those files hold and nothing more: triangle primitives with indexed float32
positions, one PBR base colour per primitive, one node per part with an optional matrix or
translation/rotation/scale. numpy only, so loading a scene costs milliseconds where importing
trimesh costs a large fraction of a second.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass

import numpy as np

_MAGIC, _JSON, _BIN = 0x46546C67, 0x4E4F534A, 0x004E4942
_COMPONENTS = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_TRIANGLES = 4


class GlbError(ValueError):
    """A GLB file this reader cannot read (the message says what is wrong)."""


@dataclass(frozen=True)
class GlbPart:
    """One node of a GLB scene: an indexed triangle mesh in the scene's frame (metres)."""

    name: str
    vertices: np.ndarray                        # (n, 3) float64
    faces: np.ndarray                           # (m, 3) int64
    color: tuple[float, float, float, float]    # base colour, RGBA in [0, 1]

    def __repr__(self) -> str:
        return f"GlbPart({self.name!r}, {len(self.vertices)} vertices, {len(self.faces)} faces)"


def _node_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], float).reshape(4, 4).T   # glTF stores column-major
    m = np.eye(4)
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, :3] *= np.asarray(node.get("scale", (1.0, 1.0, 1.0)), float)
    m[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return m


def read_glb(data: bytes) -> list[GlbPart]:
    """The parts of a GLB scene, one per mesh node, vertices moved by the node's transform.

    Raises
    ------
    GlbError
        The bytes are not a GLB 2.0 file, or use a feature this reader does not know
        (non-triangle primitives, sparse or strided accessors, nested node hierarchies).
    """
    if len(data) < 20:
        raise GlbError(f"{len(data)} bytes is too short for a GLB file")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != _MAGIC or version != 2:
        raise GlbError("not a binary glTF 2.0 file")
    offset, doc, binary = 12, None, b""
    while offset + 8 <= min(length, len(data)):
        size, kind = struct.unpack_from("<II", data, offset)
        chunk = data[offset + 8: offset + 8 + size]
        if kind == _JSON:
            doc = json.loads(chunk)
        elif kind == _BIN:
            binary = chunk
        offset += 8 + size
    if doc is None:
        raise GlbError("GLB file has no JSON chunk")
    views, accessors = doc.get("bufferViews", []), doc.get("accessors", [])

    def accessor(i: int) -> np.ndarray:
        a = accessors[i]
        if "sparse" in a or "bufferView" not in a:
            raise GlbError(f"accessor {i} is sparse or has no buffer view")
        view = views[a["bufferView"]]
        if view.get("byteStride"):
            raise GlbError(f"buffer view {a['bufferView']} is strided")
        dtype = np.dtype(_COMPONENTS[a["componentType"]]).newbyteorder("<")
        width = _WIDTH[a["type"]]
        start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        arr = np.frombuffer(binary, dtype=dtype, count=a["count"] * width, offset=start)
        return arr.reshape(a["count"], width) if width > 1 else arr

    materials = doc.get("materials", [])
    parts = []
    for n, node in enumerate(doc.get("nodes", [])):
        if node.get("children"):
            raise GlbError(f"node {n} has children; only flat scenes are read")
        if "mesh" not in node:
            continue
        m = _node_matrix(node)
        verts, faces, color = [], [], (1.0, 1.0, 1.0, 1.0)
        base = 0
        for prim in doc["meshes"][node["mesh"]]["primitives"]:
            if prim.get("mode", _TRIANGLES) != _TRIANGLES:
                raise GlbError(f"node {n}: only triangle primitives are read")
            v = accessor(prim["attributes"]["POSITION"]).astype(np.float64)
            idx = accessor(prim["indices"]).astype(np.int64) if "indices" in prim else np.arange(len(v))
            verts.append(v @ m[:3, :3].T + m[:3, 3])
            faces.append(idx.reshape(-1, 3) + base)
            base += len(v)
            if "material" in prim:
                pbr = materials[prim["material"]].get("pbrMetallicRoughness", {})
                color = tuple(float(c) for c in pbr.get("baseColorFactor", color))
        parts.append(GlbPart(node.get("name", f"node{n}"), np.concatenate(verts), np.concatenate(faces), color))
    return parts
