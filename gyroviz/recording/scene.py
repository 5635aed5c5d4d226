"""Foxglove 3D content of a recording: the GLB meshes (one SceneUpdate) and the frame transforms.

Frames: ``world`` -> ``substrate`` (Omega_z t about z) -> ``gimbal`` (phi about x) -> ``plate``
(theta about the gimbal's y), the scene graph of gyroviz.core.kinematics. Each mesh is
attached to the frame it turns with: substrate and anchors to ``substrate``, the gimbal to
``gimbal``, the plate to ``plate``.
"""

from __future__ import annotations

import struct

import numpy as np
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from gyroviz.assets import glb_files
from gyroviz.core.kinematics import orientations
from gyroviz.recording.schema import varint

FRAMES = (("world", "substrate"), ("substrate", "gimbal"), ("gimbal", "plate"))
MESH_FRAMES = {"substrate": "substrate", "anchors": "substrate", "gimbal": "gimbal", "plate": "plate"}


def mesh_glbs() -> tuple[dict[str, bytes], str]:
    """GLB bytes per body and where they came from: the files shipped in `gyroviz.assets`
    (the same meshes the viewer shows)."""
    return dict(glb_files()), "gyroviz.assets"


def scene_update(glbs: dict[str, bytes]) -> bytes:
    """One SceneUpdate with a frame-locked model entity per body."""
    update = SceneUpdate()
    for name, data in glbs.items():
        entity = update.entities.add(frame_id=MESH_FRAMES.get(name, "substrate"), id=name, frame_locked=True)
        model = entity.models.add(media_type="model/gltf-binary", data=data)
        model.pose.orientation.w = 1.0
        model.scale.x = model.scale.y = model.scale.z = 1.0
    return update.SerializeToString()


def _tf_head(parent: str, child: str) -> tuple[bytes, bytes]:
    names = b"".join(b"%c%s%s" % (tag, varint(len(n)), n) for tag, n in ((0x12, parent.encode()), (0x1A, child.encode())))
    return names + b"\x22\x00", b"\x2a\x24"  # empty translation; rotation: 4 tagged doubles


_HEADS = [_tf_head(parent, child) for parent, child in FRAMES]
_QUAT = struct.Struct("<BdBdBdBd")


def frame_transforms(t: np.ndarray, substrate_angle: np.ndarray, phi: np.ndarray,
                     theta: np.ndarray) -> list[bytes]:
    """Serialized `foxglove.FrameTransforms` (world->substrate->gimbal->plate), one per sample.

    Encoded directly (timestamp, frame ids, zero translation, rotation) — 4x faster than
    building message objects; the tests parse them with the foxglove protobuf classes.
    """
    o = orientations(substrate_angle, phi, theta)
    quats = np.stack([o.substrate_quat, o.gimbal_local, o.plate_local], axis=1).tolist()
    stamps = np.round(np.asarray(t) * 1e9).astype(np.int64).tolist()
    out = []
    for stamp, q3 in zip(stamps, quats):
        sec, nanos = divmod(stamp, 1_000_000_000)
        ts = (b"\x08" + varint(sec) if sec else b"") + (b"\x10" + varint(nanos) if nanos else b"")
        ts = b"\x0a" + varint(len(ts)) + ts
        parts = []
        for (names, rot), (x, y, z, w) in zip(_HEADS, q3):
            body = ts + names + rot + _QUAT.pack(0x09, x, 0x11, y, 0x19, z, 0x21, w)
            parts += (b"\x0a", varint(len(body)), body)
        out.append(b"".join(parts))
    return out
