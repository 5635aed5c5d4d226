"""The channels and records of a gyroviz MCAP file, shared by the writer and `recover`.

Channels (all protobuf; schemas in `schema` and foxglove_schemas_protobuf):

===================  ======================  =============================================
topic                schema                  content
===================  ======================  =============================================
/gyroviz/samples     gyroviz.SampleBlock     every sample: tau, t, phi, dphi, theta, dtheta,
                                             8192 samples a message, 4 messages a chunk
/gyroviz/plot        gyroviz.Sample          decimated samples, one per message (Foxglove Plot)
/gyroviz/envelope    gyroviz.EnvelopeBlock   slow-flow envelope tau, t, a1, a2, Psi1, Psi2
/tf                  foxglove.FrameTransforms world->substrate->gimbal->plate, decimated
/gyroviz/scene       foxglove.SceneUpdate    the GLB meshes, once, at t = 0
===================  ======================  =============================================

Log times are the physical time t = tau / omega1 in nanoseconds.
"""

from __future__ import annotations

import json
import math
import zlib
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from gyroviz.recording import scene, schema
from gyroviz.recording.mcapfile import McapWriter

TOPIC_SAMPLES = "/gyroviz/samples"
TOPIC_PLOT = "/gyroviz/plot"
TOPIC_ENVELOPE = "/gyroviz/envelope"
TOPIC_TF = "/tf"
TOPIC_SCENE = "/gyroviz/scene"
META_RUN = "gyroviz"
META_STATUS = "gyroviz.status"
CONFIG_ATTACHMENT = "config.json"
SCHEMA_VERSION = "1"
BLOCK = 8192           # samples per SampleBlock message (simulate hands over 8192 at a time)
CHUNK_BLOCKS = 4       # SampleBlocks per chunk (1.6 MB): a killed run loses at most one chunk
CHUNK_SAMPLES = CHUNK_BLOCKS * BLOCK
MAX_FRAMES = 1024      # decimated samples (plot channel and 3D frames) per run


def ns(t: float) -> int:
    """Seconds -> integer nanoseconds, the MCAP log time."""
    return int(round(t * 1e9))


def strobe_stride(n: int, samples_per_period: int, max_frames: int = MAX_FRAMES) -> int:
    """Stride of the decimated channels: 1 if the run has at most `max_frames` samples, else
    m N + 1 (N samples per drive period): a stroboscope that advances the drive phase by
    2 pi / N per frame, so the carrier is seen slowed down to one cycle per N frames while
    the amplitude follows the true envelope (docs/recording.md)."""
    if n <= max_frames:
        return 1
    m = math.ceil((n / max_frames - 1) / samples_per_period)
    return m * samples_per_period + 1


def views_stride(tau: np.ndarray, samples_per_period, drive_period: float, max_frames: int = MAX_FRAMES) -> int:
    """`strobe_stride` of a run on the time grid `tau`; `samples_per_period` (None: from the
    grid spacing) matters only for runs longer than `max_frames`."""
    if len(tau) <= max_frames:
        return 1
    spp = samples_per_period or round(drive_period / (tau[1] - tau[0]))
    return strobe_stride(len(tau), int(spp), max_frames)


@dataclass(frozen=True)
class Channels:
    samples: int
    plot: int
    tf: int
    scene: int
    envelope_schema: int


def register(w: McapWriter, exaggerate: float) -> Channels:
    """Schemas and channels of a gyroviz recording (the envelope channel comes at the end)."""
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from mcap_protobuf.schema import build_file_descriptor_set

    def own(name):
        return w.add_schema(f"gyroviz.{name}", schema.SCHEMA_DATA)

    def foxglove(cls):
        return w.add_schema(cls.DESCRIPTOR.full_name, build_file_descriptor_set(cls).SerializeToString())

    return Channels(
        samples=w.add_channel(TOPIC_SAMPLES, own("SampleBlock"), {"samples_per_message": str(BLOCK)}),
        plot=w.add_channel(TOPIC_PLOT, own("Sample")),
        tf=w.add_channel(TOPIC_TF, foxglove(FrameTransforms), {"exaggerate": repr(exaggerate)}),
        scene=w.add_channel(TOPIC_SCENE, foxglove(SceneUpdate)),
        envelope_schema=own("EnvelopeBlock"),
    )


def write_scene(w: McapWriter, ch: Channels, glbs: Mapping[str, bytes]) -> None:
    w.add_chunk([(ch.scene, 0, 0, [scene.scene_update(glbs)])])


def write_samples(w: McapWriter, ch: Channels, start: int, stop: int, tau: np.ndarray, y: np.ndarray,
                  omega1: float) -> None:
    """Samples [start, stop) of `tau` and `y` (rows phi, dphi, theta, dtheta) as chunks of
    `CHUNK_BLOCKS` SampleBlock messages; `start` is a multiple of `BLOCK`."""
    def block(s):
        e = min(s + BLOCK, stop)
        tb = tau[s:e]
        t = tb / omega1  # the expression of Run.t, so the stored t is bit-equal to run.t
        stamp = ns(t[0])
        return ch.samples, stamp, s // BLOCK, schema.block_pieces(s, (tb, t, y[0, s:e], y[1, s:e], y[2, s:e], y[3, s:e]))

    for c in range(start, stop, CHUNK_SAMPLES):
        w.add_chunk([block(s) for s in range(c, min(c + CHUNK_SAMPLES, stop), BLOCK)])


def write_views(w: McapWriter, ch: Channels, tau: np.ndarray, y: np.ndarray, start: int, stop: int, params,
                stride: int, exaggerate: float) -> None:
    """The decimated /gyroviz/plot samples and /tf frames among samples [start, stop): those
    whose index is a multiple of `stride`, so that views written piece by piece as the
    samples come are the views of the whole run."""
    idx = np.arange(-(-start // stride) * stride, stop, stride)
    if not len(idx):
        return
    t = tau[idx] / params.omega1
    plot = schema.encode_samples(idx, (tau[idx], t, y[0, idx], y[1, idx], y[2, idx], y[3, idx]))
    tfs = scene.frame_transforms(t, params.omega_z * tau[idx], exaggerate * y[0, idx], exaggerate * y[2, idx])
    size = schema.SAMPLE_SIZE
    stamps = np.round(t * 1e9).astype(np.int64).tolist()  # ns(), vectorised
    messages = []
    for j, (i, stamp) in enumerate(zip(idx.tolist(), stamps)):
        messages += ((ch.plot, stamp, i, [plot[j * size:(j + 1) * size]]), (ch.tf, stamp, i, [tfs[j]]))
    for c in range(0, len(messages), 2048):
        w.add_chunk(messages[c:c + 2048])


def write_envelope(w: McapWriter, ch: Channels, kind: str, env, omega1: float) -> None:
    if env is None or len(env.tau) == 0:
        return
    meta = {"kind": kind}
    if hasattr(env, "equations"):
        meta.update(equations=str(env.equations), refined=str(bool(getattr(env, "refined", False))))
    channel = w.add_channel(TOPIC_ENVELOPE, ch.envelope_schema, meta)
    tau = np.asarray(env.tau, float)
    t = tau / omega1
    cols = [np.asarray(getattr(env, k), float) for k in ("a1", "a2", "Psi1", "Psi2")]
    w.add_chunk([(channel, ns(t[s]), s // BLOCK, [schema.encode_envelope((tau[sl], t[sl], *(c[sl] for c in cols)))])
                 for s in range(0, len(tau), BLOCK) for sl in [slice(s, s + BLOCK)]])


def seal(meta: Mapping[str, str]) -> int:
    """CRC-32 of the canonical JSON of a metadata dict without its ``crc32`` key."""
    body = {k: v for k, v in meta.items() if k != "crc32"}
    return zlib.crc32(json.dumps(body, sort_keys=True, ensure_ascii=False).encode())


def sealed(meta: Mapping[str, str]) -> dict[str, str]:
    """`meta` plus its ``crc32``: MCAP Metadata records carry no CRC of their own, and the
    data-section CRC would cost a second pass over every sample."""
    return {**meta, "crc32": str(seal(meta))}
