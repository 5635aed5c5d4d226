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
/gyroviz/rate        gyroviz.RateBlock       a run under a rate profile: omega_z, d omega_z/d tau
                                             and psi at every sample, beside its SampleBlock
/gyroviz/sensor      gyroviz.SensorBlock     its demodulated output (rate, quadrature, |Z2|,
                                             the reading in deg/s), written at the end
===================  ======================  =============================================

Log times are the physical time t = tau / omega1 in nanoseconds.
"""

from __future__ import annotations

import json
import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gyroviz.errors import ParameterError
from gyroviz.recording import foxglove_scene, schema
from gyroviz.recording.mcapfile import McapWriter

TOPIC_SAMPLES = "/gyroviz/samples"
TOPIC_PLOT = "/gyroviz/plot"
TOPIC_ENVELOPE = "/gyroviz/envelope"
TOPIC_TF = "/tf"
TOPIC_SCENE = "/gyroviz/scene"
TOPIC_RATE = "/gyroviz/rate"
TOPIC_SENSOR = "/gyroviz/sensor"
META_RUN = "gyroviz"
META_STATUS = "gyroviz.status"
CONFIG_ATTACHMENT = "config.json"
SCHEMA_VERSION = "1"
BLOCK = 8192           # samples per SampleBlock message (simulate hands over 8192 at a time)
CHUNK_BLOCKS = 4       # SampleBlocks per chunk (1.6 MB): a killed run loses at most one chunk
CHUNK_SAMPLES = CHUNK_BLOCKS * BLOCK
MAX_FRAMES = 1024      # decimated samples (plot channel and 3D frames) per run
MAX_NS = 2**63 - 1     # log times are unsigned 64-bit; the signed range keeps every reader happy
# The channels `register` creates, in order: their ids are 1, 2, 3, 4. The sealed metadata
# promises them (key ``channels``), so a damaged Channel or Schema record is found, and the
# samples are still known by their channel id.
LAYOUT = ((TOPIC_SAMPLES, "gyroviz.SampleBlock"), (TOPIC_PLOT, "gyroviz.Sample"),
          (TOPIC_TF, "foxglove.FrameTransforms"), (TOPIC_SCENE, "foxglove.SceneUpdate"))
# A run under a rate profile has one channel more, id 5 (the sensor output, like the envelope,
# comes at the end and is not promised).
RATE_LAYOUT = ((TOPIC_RATE, "gyroviz.RateBlock"),)
FINAL_TOPICS = (TOPIC_ENVELOPE, TOPIC_SENSOR)  # channels added when the run is finished


def ns(t: float) -> int:
    """Seconds -> integer nanoseconds, the MCAP log time."""
    return round(t * 1e9)


def check_time_span(tau_end: float, omega1: float) -> None:
    """Refuse a run whose physical end time t = tau_end / omega1 has no nanosecond log time."""
    t_end = float(tau_end) / float(omega1)
    if not (math.isfinite(t_end) and 0 <= t_end * 1e9 < MAX_NS):
        raise ParameterError(f"tau_end={tau_end!r} with omega1={omega1!r} is not allowed: the run ends at "
                             f"t = {t_end:.4g} s, past the {MAX_NS / 1e9:.3g} s that MCAP nanosecond log times "
                             "can hold; raise omega1 or shorten the run")


def schema_data() -> dict[str, bytes]:
    """Schema name -> Schema record data, for every schema of a gyroviz recording."""
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from mcap_protobuf.schema import build_file_descriptor_set

    data = {f"gyroviz.{n}": schema.SCHEMA_DATA for n in schema.MESSAGES}
    for cls in (FrameTransforms, SceneUpdate):
        data[cls.DESCRIPTOR.full_name] = build_file_descriptor_set(cls).SerializeToString()
    return data


def layout(rate: bool = False) -> tuple:
    """The channels `register` creates, in order (ids 1, 2, ...)."""
    return LAYOUT + RATE_LAYOUT if rate else LAYOUT


def promise(rate: bool = False) -> str:
    """The ``channels`` metadata value: ``id=topic=schema=crc32 of the schema data;...``."""
    data = schema_data()
    return ";".join(f"{i}={topic}={name}={zlib.crc32(data[name])}" for i, (topic, name) in enumerate(layout(rate), 1))


def parse_promise(text: str | None) -> dict[int, tuple[str, str, int | None]]:
    """Channel id -> (topic, schema name, schema CRC or None) promised by the metadata; files
    written before the promise was stored had the same channels in the same order."""
    if text is None:
        return {i: (topic, name, None) for i, (topic, name) in enumerate(LAYOUT, 1)}
    out: dict[int, tuple[str, str, int | None]] = {}
    for item in text.split(";"):
        i, topic, name, crc = item.split("=")
        out[int(i)] = (topic, name, int(crc))
    return out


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
    rate: int | None = None
    sensor_schema: int | None = None


def register(w: McapWriter, exaggerate: float, rate_profile: str | None = None) -> Channels:
    """Schemas and channels of a gyroviz recording, in the order of `layout` (the envelope
    and sensor channels come at the end). `rate_profile`: the JSON of the run's rate profile,
    which adds the /gyroviz/rate channel (and names the profile in its metadata)."""
    data = schema_data()
    meta = {TOPIC_SAMPLES: {"samples_per_message": str(BLOCK)}, TOPIC_TF: {"exaggerate": repr(exaggerate)},
            TOPIC_RATE: {"samples_per_message": str(BLOCK), "profile": rate_profile or ""}}
    ids = [w.add_channel(topic, w.add_schema(name, data[name]), meta.get(topic))
           for topic, name in layout(rate_profile is not None)]
    envelope = w.add_schema("gyroviz.EnvelopeBlock", data["gyroviz.EnvelopeBlock"])
    sensor = w.add_schema("gyroviz.SensorBlock", data["gyroviz.SensorBlock"]) if rate_profile is not None else None
    samples, plot, tf, scene_ = ids[:4]
    return Channels(samples, plot, tf, scene_, envelope_schema=envelope, rate=ids[4] if len(ids) > 4 else None,
                    sensor_schema=sensor)


def recording_bytes(samples: int, rate: bool = False) -> int:
    """An upper estimate of the size of a recording of `samples` samples: six float64 a
    sample in the sample blocks (three more with a rate profile), their message and chunk
    records, the views and the scene."""
    per_sample = 6 * 8 + 4 + (3 * 8 if rate else 0)
    return int(samples * per_sample) + 8 * MAX_FRAMES * 1024 + 16 * 2**20


def write_scene(w: McapWriter, ch: Channels, glbs: Mapping[str, bytes]) -> None:
    w.add_chunk([(ch.scene, 0, 0, [foxglove_scene.scene_update(glbs)])])


def write_samples(w: McapWriter, ch: Channels, start: int, stop: int, tau: np.ndarray, y: np.ndarray,
                  omega1: float, rate=None) -> None:
    """Samples [start, stop) of `tau` and `y` (rows phi, dphi, theta, dtheta) as chunks of
    `CHUNK_BLOCKS` SampleBlock messages; `start` is a multiple of `BLOCK`. `rate`: the columns
    (omega_z, d omega_z, psi) of the same samples, each block's RateBlock beside it in its chunk."""
    def block(s):
        e = min(s + BLOCK, stop)
        tb = tau[s:e]
        t = tb / omega1  # the expression of Run.t, so the stored t is bit-equal to run.t
        stamp = ns(t[0])
        out = [(ch.samples, stamp, s // BLOCK, schema.block_pieces(s, (tb, t, y[0, s:e], y[1, s:e], y[2, s:e], y[3, s:e])))]
        if rate is not None and ch.rate is not None:
            out.append((ch.rate, stamp, s // BLOCK, schema.rate_pieces(s, [c[s - start:e - start] for c in rate])))
        return out

    for c in range(start, stop, CHUNK_SAMPLES):
        w.add_chunk([m for s in range(c, min(c + CHUNK_SAMPLES, stop), BLOCK) for m in block(s)])


def write_views(w: McapWriter, ch: Channels, tau: np.ndarray, y: np.ndarray, start: int, stop: int, params,
                stride: int, exaggerate: float, psi: np.ndarray | None = None) -> None:
    """The decimated /gyroviz/plot samples and /tf frames among samples [start, stop): those
    whose index is a multiple of `stride`, so that views written piece by piece as the
    samples come are the views of the whole run. `psi`: the substrate's yaw at samples
    [start, stop) (a rate profile), else omega_z tau."""
    idx = np.arange(-(-start // stride) * stride, stop, stride)
    if not len(idx):
        return
    t = tau[idx] / params.omega1
    plot = schema.encode_samples(idx, (tau[idx], t, y[0, idx], y[1, idx], y[2, idx], y[3, idx]))
    yaw = params.omega_z * tau[idx] if psi is None else psi[idx - start]
    tfs = foxglove_scene.frame_transforms(t, yaw, exaggerate * y[0, idx], exaggerate * y[2, idx])
    size = schema.SAMPLE_SIZE
    stamps = np.round(t * 1e9).astype(np.int64).tolist()  # ns(), vectorised
    messages: list[tuple[int, int, int, list[bytes]]] = []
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
    messages = [(channel, ns(t[s]), s // BLOCK, [schema.encode_envelope((tau[sl], t[sl], *(c[sl] for c in cols)))])
                for s in range(0, len(tau), BLOCK) for sl in [slice(s, s + BLOCK)]]
    for c in range(0, len(messages), CHUNK_BLOCKS):  # chunks of bounded size, like the samples'
        w.add_chunk(messages[c:c + CHUNK_BLOCKS])


def write_sensor(w: McapWriter, ch: Channels, trace, omega1: float) -> None:
    """The demodulated output `trace` (`gyroviz.core.sensor.SensorTrace`) on /gyroviz/sensor,
    its calibration in the channel metadata."""
    if trace is None or ch.sensor_schema is None or len(trace.tau) == 0:
        return
    meta = {"scale_factor": repr(float(trace.scale_factor)), "chi": repr(float(trace.chi)),
            "cutoff": repr(float(trace.cutoff)), "stride": str(int(trace.stride))}
    channel = w.add_channel(TOPIC_SENSOR, ch.sensor_schema, meta)
    tau = np.asarray(trace.tau, float)
    t = tau / omega1
    calibrated = math.isfinite(trace.scale_factor) and trace.scale_factor != 0
    to_dps = omega1 / (math.pi / 180.0) / trace.scale_factor if calibrated else 0.0
    cols = [np.asarray(trace.index, float), tau, t, np.asarray(trace.rate, float),
            np.asarray(trace.quadrature, float), np.asarray(trace.envelope, float)]
    cols += [c * to_dps for c in cols[3:5]] if calibrated else [np.empty(0), np.empty(0)]
    messages = [(channel, ns(t[s]), s // BLOCK, [schema.encode_sensor([c[s:s + BLOCK] for c in cols])])
                for s in range(0, len(tau), BLOCK)]
    for c in range(0, len(messages), CHUNK_BLOCKS):
        w.add_chunk(messages[c:c + CHUNK_BLOCKS])


def seal(meta: Mapping[str, str]) -> int:
    """CRC-32 of the canonical JSON of a metadata dict without its ``crc32`` key."""
    body = {k: v for k, v in meta.items() if k != "crc32"}
    return zlib.crc32(json.dumps(body, sort_keys=True, ensure_ascii=False).encode())


def sealed(meta: Mapping[str, str]) -> dict[str, str]:
    """`meta` plus its ``crc32``: MCAP Metadata records carry no CRC of their own, and the
    data-section CRC would cost a second pass over every sample."""
    return {**meta, "crc32": str(seal(meta))}
