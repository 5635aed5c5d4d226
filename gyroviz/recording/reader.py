"""`load`: a gyroviz recording back as a Run (bit-exact), its envelope, parameters and metadata.

Every file is read linearly with the mcap `StreamReader`, CRC checks on: chunk CRCs, the
summary CRC, the sealed gyroviz metadata and the configuration attachment. Any defect is
one `RecordingError` naming the file and what is wrong — never silently wrong data.
"""

from __future__ import annotations

import io
import json
import math
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import (
    EndOfFile,
    InvalidMagic,
    McapError,
    RecordLengthLimitExceeded,
)
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import CRCValidationError, StreamReader

from gyroviz.core.params import PARAM_NAMES, Params
from gyroviz.core.simulate import Run, SolverStats
from gyroviz.errors import GyrovizError, RecordingError
from gyroviz.filelock import check_not_live
from gyroviz.files import NotARegularFile, open_regular
from gyroviz.recording import channels, schema

try:
    import zstandard
except ImportError:  # pragma: no cover
    zstandard = None  # type: ignore[assignment]
_ZSTD_ERROR = zstandard.ZstdError if zstandard is not None else ValueError
try:
    import lz4.frame
except ImportError:  # pragma: no cover
    lz4 = None
try:  # ISA-L's CRC-32: the same polynomial, several times faster than zlib's
    from isal.isal_zlib import crc32
except ImportError:  # pragma: no cover
    from zlib import crc32

MAGIC = b"\x89MCAP0\r\n"
FOOTER_BYTES = 1 + 8 + 8 + 8 + 4


@dataclass(frozen=True, eq=False)
class Recording:
    """A loaded recording.

    Attributes
    ----------
    path : Path
    run : Run
        The recorded run, equal to the simulated one bit for bit (stats included).
    envelope : Envelope, HarmonicEnvelope or None
        The stored envelope: a `gyroviz.core.slowflow.Envelope` for a slow flow, a
        `HarmonicEnvelope` for a per-period fit, None if the run did not finish.
    params : Params
    metadata : dict of str
        The ``gyroviz`` Metadata record (exact float reprs: ``params.c1``, ``solver.rtol``...).
    status : dict of str
        The closing ``gyroviz.status`` record; empty for a recovered file.
    config : dict
        The ``config.json`` attachment.
    rate : RateProfile or None
        The input-rate profile of a run made under one (also ``run.rate``), rebuilt from the
        metadata; None for a constant rate (and for recordings made before profiles were kept).
    rate_columns : RateColumns or None
        omega_z, its derivative and psi at every sample, as recorded on /gyroviz/rate.
    sensor : SensorTrace or None
        The demodulated output recorded on /gyroviz/sensor (`gyroviz sensor --record`).
    """

    path: Path
    run: Run
    envelope: Any
    params: Params
    metadata: dict
    status: dict
    config: dict = field(repr=False)
    rate: Any = None
    rate_columns: Any = None
    sensor: Any = None

    @property
    def name(self) -> str:
        return self.metadata.get("name", self.path.name.split(".mcap")[0])

    @property
    def preset(self) -> str:
        return self.metadata.get("preset", "")

    @property
    def model(self) -> str:
        return self.run.model

    @property
    def complete(self) -> bool:
        """True if the run finished and was recorded to its end."""
        return self.status.get("status") == "complete"

    @property
    def state(self) -> str:
        """"complete", or why not: "failed", "interrupted", "unfinished", "recovered"..."""
        return self.status.get("status", "incomplete")


@dataclass(frozen=True, eq=False)
class RateColumns:
    """The input rate recorded beside every sample (nondimensional)."""

    omega_z: np.ndarray
    domega_z: np.ndarray
    psi: np.ndarray


def load(path: str | os.PathLike) -> Recording:
    """Load a gyroviz MCAP recording.

    Parameters
    ----------
    path : path
        A ``.mcap`` recording (or a ``.mcap.part`` that was closed after a failure).

    Returns
    -------
    Recording
        ``run``, ``envelope``, ``params``, ``metadata``, ``status``, ``config``.

    Raises
    ------
    RecordingError
        The file is missing, empty, not MCAP, not a gyroviz recording, truncated (a killed
        writer: see `gyroviz.recording.recover`) or damaged (a CRC does not match).
    """
    path = Path(path)
    with _open(path) as f:
        content = scan(f, path)
    return content.recording(path)


# Scanning --------------------------------------------------------------------------------------
@dataclass
class Content:
    """Everything gyroviz uses from an MCAP file, in file order."""

    metadata: dict = field(default_factory=dict)
    status: dict = field(default_factory=dict)
    config: dict | None = None
    config_bytes: bytes | None = None
    channels: dict = field(default_factory=dict)      # id -> Channel
    schemas: dict = field(default_factory=dict)       # id -> Schema
    blocks: list = field(default_factory=list)        # (start, {field number: array}, Message)
    envelope: list = field(default_factory=list)
    envelope_channel: Channel | None = None
    rate_blocks: list = field(default_factory=list)   # (start, {field number: array})
    sensor: list = field(default_factory=list)
    sensor_channel: Channel | None = None
    scene: Message | None = None
    footer: Footer | None = None
    promised: dict = field(default_factory=dict)      # channel id -> (topic, schema, crc), from the metadata
    data_channels: dict = field(default_factory=dict)  # id -> Channel, before DataEnd
    data_schemas: dict = field(default_factory=dict)
    summary_channels: dict = field(default_factory=dict)  # their copies in the summary
    summary_schemas: dict = field(default_factory=dict)
    data_end: bool = False
    truncated_at: int | None = None                   # byte offset, with tolerate_truncation or salvage
    damage: str = ""                                  # what broke the read off, with salvage
    counts: dict = field(default_factory=dict)        # channel id -> messages read
    statistics: Statistics | None = None              # the summary's
    problem: str = ""

    def topic(self, channel_id: int) -> str | None:
        """The topic of a channel: as promised by the sealed metadata, else as its record says."""
        if channel_id in self.promised:
            return self.promised[channel_id][0]
        ch = self.channels.get(channel_id)
        return ch.topic if ch is not None else None

    def recording(self, path: Path) -> Recording:
        meta = self.metadata
        params = params_from_metadata(meta, path)
        tau, y = self.samples(path)
        if not len(tau):
            state = self.status.get("status", "unfinished")
            raise RecordingError(f"{path}: holds no samples (a {state} run that stopped before its first one: "
                                 f"{self.status.get('message', '')})")
        spp = samples_per_period(meta, path)
        if spp is None:
            spp = round(params.drive_period / (tau[1] - tau[0])) if len(tau) > 1 else 32
        stats = _stats(self.status, meta)
        profile = rate_from_metadata(meta, path)
        run = Run(tau, y[0], y[1], y[2], y[3], params, meta.get("model", "cubic"), spp, stats,
                  settings_from_metadata(meta), profile)
        return Recording(path, run, self.envelope_object(params), params, dict(meta), dict(self.status),
                         self.config or {}, profile, self.rate_columns(len(tau), path) if profile else None,
                         self.sensor_object(path) if profile else None)

    def rate_columns(self, n: int, path: Path) -> RateColumns | None:
        """The /gyroviz/rate columns of samples [0, n), or None if they are not all there."""
        cols = np.empty((3, n))
        seen = 0
        for start, arrays in self.rate_blocks:
            m = len(arrays.get(2, ()))
            if start != seen or any(len(arrays.get(k, ())) != m for k in (2, 3, 4)):
                raise RecordingError(f"{path}: is damaged: the /gyroviz/rate blocks do not follow on at sample {seen}")
            if start >= n:
                break
            m = min(m, n - start)
            for row, number in enumerate((2, 3, 4)):
                cols[row, start:start + m] = arrays[number][:m]
            seen = start + m
        if seen < n:
            return None
        return RateColumns(cols[0], cols[1], cols[2])

    def sensor_object(self, path: Path):
        if not self.sensor:
            return None
        from gyroviz.core.sensor import SensorTrace

        number = {name: i + 1 for i, name in enumerate(schema.SENSOR_FIELDS)}
        cols = {k: np.concatenate([b.get(number[k], np.empty(0)) for b in self.sensor]) for k in schema.SENSOR_FIELDS}
        n = len(cols["tau"])
        if any(len(cols[k]) != n for k in ("index", "t", "rate", "quadrature", "envelope")):
            raise RecordingError(f"{path}: is damaged: the /gyroviz/sensor columns differ in length")
        meta = self.sensor_channel.metadata if self.sensor_channel is not None else {}
        try:
            sf, chi = float(meta.get("scale_factor", "nan")), float(meta.get("chi", "0"))
            cutoff, stride = float(meta.get("cutoff", "nan")), int(meta.get("stride", "1"))
        except ValueError:
            raise RecordingError(f"{path}: is damaged: the /gyroviz/sensor channel's calibration cannot be read") from None
        return SensorTrace(cols["index"].astype(np.int64), cols["tau"], cols["rate"], cols["quadrature"],
                           cols["envelope"], chi, sf, cutoff, stride)

    def samples(self, path: Path, strict: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """tau (n,) and y (4, n) of the sample blocks contiguous from sample 0; with
        `strict` a gap is an error, else the samples stop at the first gap."""
        n, count = 0, 0
        for start, cols, _ in self.blocks:
            if start != n:
                if strict:
                    raise RecordingError(f"{path}: is damaged: samples {n}..{start} are missing from /gyroviz/samples")
                break
            n += len(cols.get(2, ()))
            count += 1
        tau = np.empty(n)
        y = np.empty((4, n))
        for start, cols, _ in self.blocks[:count]:
            m = len(cols[2])
            tau[start:start + m] = cols[2]
            for row, number in enumerate((4, 5, 6, 7)):
                y[row, start:start + m] = cols[number]
        return tau, y

    def envelope_object(self, params: Params):
        if not self.envelope:
            return None
        cols = {k: np.concatenate([b[i + 1] for b in self.envelope]) for i, k in enumerate(schema.ENVELOPE_FIELDS)}
        meta = self.envelope_channel.metadata if self.envelope_channel else {}
        if meta.get("kind") == "slowflow":
            from gyroviz.core.slowflow import Envelope

            s, tau = params.sigma, cols["tau"]
            return Envelope(tau, cols["a1"], cols["a2"], cols["Psi1"], cols["Psi2"],
                            s * tau - cols["Psi1"], s * tau - cols["Psi2"], params,
                            meta.get("equations", "corrected"), meta.get("refined", "False") == "True")
        from gyroviz.core.steady import HarmonicEnvelope

        return HarmonicEnvelope(cols["tau"], cols["a1"], cols["a2"], cols["Psi1"], cols["Psi2"])


def scan(f, path: Path, *, tolerate_truncation: bool = False, salvage: bool = False) -> Content:
    """Read every record of an open MCAP file with CRC checks; see `Content`.

    With `tolerate_truncation` a file that ends early (a killed writer) gives the records
    before the incomplete one, and `Content.truncated_at`; damage elsewhere still raises.
    With `salvage`, damage anywhere gives the records before it (all of them if only the
    summary is damaged), `Content.truncated_at` and the damage in `Content.damage`.

    A file that ends with the MCAP magic was written to its end: a record it cannot read
    is damage, never truncation. After the read, every record gyroviz depends on is checked
    against what the sealed metadata promises and what the summary and the closing status
    count (`_verify`), since the mcap reader skips a record whose opcode is damaged and no
    CRC covers Channel, Schema, Metadata or Attachment records.
    """
    size = os.fstat(f.fileno()).st_size
    if size == 0:
        raise RecordingError(f"{path}: is empty (0 bytes), not an MCAP recording")
    head = f.read(8)
    f.seek(max(0, size - len(MAGIC)))
    whole = size >= 2 * len(MAGIC) and f.read(len(MAGIC)) == MAGIC
    f.seek(0)
    if head != MAGIC[:len(head)] or len(head) < 8:
        raise RecordingError(f"{path}: is not an MCAP file (it does not start with the MCAP magic bytes)")
    content = Content()
    last_good = 8

    def damaged(what: str) -> Content:
        if not salvage:
            raise RecordingError(f"{path}: is {what}; 'gyroviz recover {path}' saves the samples before "
                                 "the damage") from None
        content.damage = what
        if content.truncated_at is None:
            content.truncated_at = last_good
        return content

    try:
        for record in StreamReader(f, validate_crcs=True, record_size_limit=size, emit_chunks=True).records:
            if isinstance(record, Chunk):
                for inner in _chunk_records(record):
                    _take(content, inner, path)
            else:
                _take(content, record, path)
            last_good = f.tell()
    except (EndOfFile, CRCValidationError, InvalidMagic, McapError, struct.error, ValueError,
            UnicodeDecodeError, RuntimeError, KeyError, IndexError, MemoryError, OverflowError,
            _ZSTD_ERROR, _ChunkError) as exc:
        if isinstance(exc, RecordingError):  # found by _take: a bad metadata CRC, bad protobuf...
            if salvage and str(exc).startswith(f"{path}: is damaged: "):
                return damaged("damaged: " + str(exc).removeprefix(f"{path}: is damaged: "))
            raise
        # a record longer than what is left of the file: cut off (RecordLengthLimitExceeded)
        at_end = f.tell() >= size or isinstance(exc, (EndOfFile, RecordLengthLimitExceeded))
        if at_end and not whole:
            if tolerate_truncation:
                content.truncated_at = last_good
                if content.metadata:
                    try:
                        _verify(content, path, whole=False)
                    except RecordingError as bad:
                        if not salvage:
                            raise
                        return damaged(str(bad).removeprefix(f"{path}: is "))
                return content
            where = (f"it ends after byte {size} without its summary and footer" if last_good >= size
                     else f"it ends inside a record after byte {last_good} of {size}")
            raise RecordingError(f"{path}: is truncated: {where} (a writer that was killed?); "
                                 f"'gyroviz recover {path}' rebuilds what it holds") from None
        if not content.metadata:
            raise RecordingError(f"{path}: is not a readable MCAP file: {_describe(exc)} near byte {f.tell()} "
                                 f"of {size}") from None
        return damaged(f"damaged near byte {f.tell()} of {size}: {_describe(exc)}")
    if content.footer is None:  # pragma: no cover - the reader stops only at a footer
        raise RecordingError(f"{path}: is truncated: no footer")
    try:
        _check_summary_crc(f, content.footer, size, path)
        _check_counts(content, path)
        if content.metadata:
            _verify(content, path, whole=True)
    except RecordingError as exc:
        if not content.metadata and not salvage:
            raise
        last_good = size
        return damaged(str(exc).removeprefix(f"{path}: is "))
    if not content.metadata:
        raise RecordingError(f"{path}: is an MCAP file but not a gyroviz recording (no sealed "
                             f"'{channels.META_RUN}' metadata)")
    return content


# A chunk may declare any size: a few bytes of zstd can claim gigabytes. gyroviz writes
# chunks of about 1.6 MB; a larger one is read only up to this bound.
CHUNK_LIMIT = 256 << 20


class _ChunkError(McapError):
    pass


def _chunk_records(chunk: Chunk):
    """The records of a chunk, decompressed within `CHUNK_LIMIT` and CRC-checked."""
    want = chunk.uncompressed_size
    if want > CHUNK_LIMIT:
        raise _ChunkError(f"a chunk declares {want:,} bytes uncompressed, more than the {CHUNK_LIMIT >> 20} MiB "
                          "gyroviz reads")
    if chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "zstd" and zstandard is not None:
        with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data)) as r:
            data = r.read(want + 1)
    elif chunk.compression == "lz4" and lz4 is not None:
        with lz4.frame.LZ4FrameFile(io.BytesIO(chunk.data)) as r:
            data = r.read(want + 1)
    else:
        raise _ChunkError(f"a chunk is compressed with {chunk.compression!r}, which this installation cannot read")
    if len(data) != want:
        raise _ChunkError(f"a chunk holds {len(data):,} bytes uncompressed but declares {want:,}")
    if chunk.uncompressed_crc and crc32(data) != chunk.uncompressed_crc:
        raise CRCValidationError(expected=chunk.uncompressed_crc, actual=crc32(data), record=chunk)
    stream = ReadDataStream(io.BytesIO(data))
    while stream.count < want:
        opcode = stream.read1()
        length = stream.read8()
        if length > want - stream.count:
            raise _ChunkError(f"a record in a chunk declares {length:,} bytes, past the chunk's end")
        start = stream.count
        if opcode == Opcode.MESSAGE:
            yield Message.read(stream, length)
        elif opcode == Opcode.CHANNEL:
            yield Channel.read(stream)
        elif opcode == Opcode.SCHEMA:
            yield Schema.read(stream)
        skip = length - (stream.count - start)
        if skip < 0:
            raise _ChunkError("a record in a chunk runs past its declared length")
        if skip:
            stream.read(skip)


def _check_counts(c: Content, path: Path) -> None:
    """The messages read, per channel, against the summary's Statistics."""
    if c.statistics is None:
        return
    for channel, want in c.statistics.channel_message_counts.items():
        got = c.counts.get(channel, 0)
        if got != want:
            topic = c.channels[channel].topic if channel in c.channels else f"channel {channel}"
            raise RecordingError(f"{path}: is damaged: {got} messages on {topic} could be read, the summary "
                                 f"counts {want} (a record skipped?)")


def _verify(c: Content, path: Path, whole: bool) -> None:
    """Every record gyroviz reads, against the sealed metadata, the summary and the status.

    - the channels and schemas the metadata promises are in the file as promised (a flipped
      byte in a Channel or Schema record, which no CRC covers, would hide its messages);
    - the data section's Channel and Schema records equal the summary's copies;
    - a whole file holds its closing status and its configuration (a record whose opcode or
      name is damaged is skipped by a reader, not reported);
    - the samples and the messages per topic read equal what the status counts.
    """
    bad = f"{path}: is damaged: "
    for cid, (topic, name, crc) in c.promised.items():
        ch = c.data_channels.get(cid)
        if ch is None:
            if whole or c.counts.get(cid):
                raise RecordingError(f"{bad}the channel record of {topic} (id {cid}) is missing")
            continue
        sch = c.data_schemas.get(ch.schema_id)
        if ch.topic != topic or sch is None or sch.name != name:
            raise RecordingError(f"{bad}the channel record of {topic} (id {cid}) reads as {ch.topic!r} with schema "
                                 f"{sch.name if sch else ch.schema_id!r}, not {name!r}")
        if crc is not None and zlib.crc32(sch.data) != crc:
            raise RecordingError(f"{bad}the schema {name} of {topic} fails its CRC check")
    for cid, ch in c.data_channels.items():
        if cid not in c.promised and ch.topic not in channels.FINAL_TOPICS:
            raise RecordingError(f"{bad}a channel record reads {ch.topic!r} (id {cid}), which a gyroviz recording "
                                 "does not have")
    for what, data, summary in (("channel", c.data_channels, c.summary_channels),
                                ("schema", c.data_schemas, c.summary_schemas)):
        for key, record in summary.items():
            if data.get(key) != record:
                raise RecordingError(f"{bad}the {what} record {key} differs from its copy in the summary")
    if whole:
        if not c.status:
            raise RecordingError(f"{bad}its closing '{channels.META_STATUS}' record is missing")
        if "config_crc32" in c.metadata and c.config_bytes is None:
            raise RecordingError(f"{bad}its {channels.CONFIG_ATTACHMENT} attachment is missing")
    if c.status:
        n = sum(len(b[1].get(2, ())) for b in c.blocks)
        want = c.status.get("samples")
        if want is not None and str(n) != want:
            raise RecordingError(f"{bad}{n} samples could be read, its status counts {want}")
        counts = c.status.get("messages")
        if counts is not None:
            try:
                counts = json.loads(counts)
            except ValueError:
                raise RecordingError(f"{bad}its status' message counts are not valid JSON") from None
            by_topic: dict[str, int] = {}
            for cid, k in c.counts.items():
                topic = c.topic(cid) or ""
                by_topic[topic] = by_topic.get(topic, 0) + k
            for topic, k in counts.items():
                if by_topic.get(topic, 0) != k:
                    raise RecordingError(f"{bad}{by_topic.get(topic, 0)} messages on {topic} could be read, "
                                         f"its status counts {k}")


def _take(c: Content, record, path: Path) -> None:
    if isinstance(record, Schema):
        (c.summary_schemas if c.data_end else c.data_schemas)[record.id] = record
        c.schemas[record.id] = record
    elif isinstance(record, Channel):
        (c.summary_channels if c.data_end else c.data_channels)[record.id] = record
        c.channels[record.id] = record
        if record.topic == channels.TOPIC_ENVELOPE and record.id not in c.promised:
            c.envelope_channel = record
        if record.topic == channels.TOPIC_SENSOR and record.id not in c.promised:
            c.sensor_channel = record
    elif isinstance(record, Message):
        topic = c.topic(record.channel_id)
        if topic is None:
            raise RecordingError(f"{path}: is damaged: a message on unknown channel {record.channel_id}")
        c.counts[record.channel_id] = c.counts.get(record.channel_id, 0) + 1
        if not c.metadata:
            return  # not (yet) a gyroviz recording: counted, not decoded
        if topic == channels.TOPIC_SAMPLES:
            scalars, arrays = _decode(record.data, path, topic)
            c.blocks.append((scalars.get(1, 0), arrays, record))
            if any(len(arrays.get(k, ())) != len(arrays.get(2, ())) for k in range(2, 8)):
                raise RecordingError(f"{path}: is damaged: a sample block with columns of unequal length")
        elif topic == channels.TOPIC_SCENE:
            c.scene = record
        elif topic == channels.TOPIC_ENVELOPE:
            c.envelope.append(_decode(record.data, path, topic)[1])
        elif topic == channels.TOPIC_RATE:
            scalars, arrays = _decode(record.data, path, topic)
            c.rate_blocks.append((scalars.get(1, 0), arrays))
        elif topic == channels.TOPIC_SENSOR:
            c.sensor.append(_decode(record.data, path, topic)[1])
    elif isinstance(record, Metadata):
        if record.name in (channels.META_RUN, channels.META_STATUS):
            meta = dict(record.metadata)
            if "crc32" not in meta:
                if record.name == channels.META_RUN:
                    return  # unsealed: not written by gyroviz (or its seal is damaged): foreign
                raise RecordingError(f"{path}: is damaged: the '{record.name}' metadata has lost its seal (crc32)")
            if str(channels.seal(meta)) != meta["crc32"]:
                raise RecordingError(f"{path}: is damaged: the '{record.name}' metadata fails its CRC check")
            meta.pop("crc32", None)
            if record.name == channels.META_RUN:
                try:
                    c.promised = channels.parse_promise(meta.get("channels"))
                except ValueError:
                    raise RecordingError(f"{path}: is damaged: its channel list {meta.get('channels')!r} "
                                         "cannot be read") from None
                c.metadata = meta
            else:
                c.status = meta
    elif isinstance(record, Attachment) and record.name == channels.CONFIG_ATTACHMENT:
        want = c.metadata.get("config_crc32")
        if want is not None and str(zlib.crc32(record.data)) != want:
            raise RecordingError(f"{path}: is damaged: the {channels.CONFIG_ATTACHMENT} attachment fails its CRC check")
        c.config_bytes = record.data
        try:
            c.config = json.loads(record.data)
        except (ValueError, RecursionError):
            raise RecordingError(f"{path}: is damaged: {channels.CONFIG_ATTACHMENT} is not valid JSON") from None
    elif isinstance(record, DataEnd):
        c.data_end = True
    elif isinstance(record, Statistics):
        c.statistics = record
    elif isinstance(record, Footer):
        c.footer = record


def _decode(data: bytes, path: Path, topic: str):
    try:
        return schema.decode_fields(data)
    except schema.WireError as exc:
        raise RecordingError(f"{path}: is damaged: a {topic} message is not valid protobuf ({exc})") from None


def _check_summary_crc(f, footer: Footer, size: int, path: Path) -> None:
    """The footer's offsets, checked before use, and the summary CRC."""
    footer_start = size - len(MAGIC) - FOOTER_BYTES
    for name in ("summary_start", "summary_offset_start"):
        at = getattr(footer, name)
        if at and not 8 <= at <= footer_start:
            raise RecordingError(f"{path}: is damaged: the footer's {name} {at} points outside the summary "
                                 f"section (bytes 8..{footer_start})")
    if footer.summary_offset_start and footer.summary_offset_start < footer.summary_start:
        raise RecordingError(f"{path}: is damaged: the footer's summary_offset_start {footer.summary_offset_start}"
                             f" comes before its summary_start {footer.summary_start}")
    if not footer.summary_crc:
        return
    # the CRC covers the summary (none: nothing) and the footer up to the CRC itself
    start = footer.summary_start or footer_start
    f.seek(start)
    data = f.read(size - len(MAGIC) - 4 - start)
    if zlib.crc32(data) != footer.summary_crc:
        raise RecordingError(f"{path}: is damaged: the summary section fails its CRC check")


def _describe(exc: Exception) -> str:
    if isinstance(exc, CRCValidationError):
        return (f"CRC mismatch in a {type(exc.record).__name__.lower()} "
                f"(stored {exc.expected:#010x}, computed {exc.actual:#010x})")
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


class _open:
    """Open a recording for reading, with the file named in any error."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        try:
            fd = open_regular(self.path)
        except FileNotFoundError:
            raise RecordingError(f"{self.path}: does not exist") from None
        except IsADirectoryError:
            raise RecordingError(f"{self.path}: is a directory, not an MCAP recording") from None
        except NotARegularFile as exc:
            raise RecordingError(f"{self.path}: is {exc.kind}, not an MCAP recording (a regular file is needed)") from None
        except OSError as exc:
            raise RecordingError(f"{self.path}: cannot be read: {exc.strerror or exc}") from None
        try:
            check_not_live(self.path)
        except RecordingError:
            os.close(fd)
            raise
        self.f = os.fdopen(fd, "rb", buffering=1 << 20)
        return self.f

    def __exit__(self, *exc):
        self.f.close()
        return False


# Metadata -----------------------------------------------------------------------------------------
def params_from_metadata(meta: dict, path: Path) -> Params:
    values = {}
    for name in PARAM_NAMES:
        text = meta.get(f"params.{name}")
        if text is None:
            raise RecordingError(f"{path}: is not a complete gyroviz recording: parameter {name!r} is missing")
        try:
            values[name] = float(text)
        except ValueError:
            raise RecordingError(f"{path}: is damaged: parameter {name}={text!r} is not a number") from None
    try:
        return Params(**values)
    except GyrovizError as exc:
        raise RecordingError(f"{path}: holds parameters gyroviz does not accept: {exc}") from None


def rate_from_metadata(meta: dict, path: Path):
    """The recorded rate profile (``rate.profile``), or None for a run at a constant rate."""
    text = meta.get("rate.profile")
    if not text:
        return None
    from gyroviz.core.rate import RateProfile

    try:
        spec = json.loads(text)
        if not isinstance(spec, dict):
            raise ValueError(spec)
        return RateProfile.from_spec(spec)
    except (ValueError, RecursionError):
        raise RecordingError(f"{path}: is damaged: its rate profile {text[:80]!r} is not a JSON object") from None
    except GyrovizError as exc:
        raise RecordingError(f"{path}: holds a rate profile gyroviz does not accept: {exc}") from None


def samples_per_period(meta: dict, path: Path) -> int | None:
    """The recorded ``solver.samples_per_period`` (None if not recorded)."""
    text = meta.get("solver.samples_per_period")
    if text is None:
        return None
    from gyroviz.core.settings import MIN_SAMPLES_PER_PERIOD, check_samples_per_period

    try:
        return check_samples_per_period(int(text))
    except (ValueError, GyrovizError):
        raise RecordingError(f"{path}: holds solver settings gyroviz does not accept: samples_per_period={text!r} "
                             f"(an integer >= {MIN_SAMPLES_PER_PERIOD})") from None


def settings_from_metadata(meta: dict):
    """The `SolverSettings` a recording was made with, or None when it lacks some of them
    (or they are not ones gyroviz accepts: the run is still shown, without them)."""
    from gyroviz.core.settings import SolverSettings

    try:
        return SolverSettings(float(meta["solver.tau_end"]), meta.get("model", "cubic"),
                              int(meta["solver.samples_per_period"]), float(meta["solver.rtol"]),
                              float(meta["solver.atol"]))
    except (KeyError, ValueError, GyrovizError):
        return None


def _stats(status: dict, meta: dict) -> SolverStats:
    def num(key, kind, default):
        try:
            return kind(status[key])
        except (KeyError, ValueError):
            return default

    rtol = num("stats.rtol", float, _float(meta.get("solver.rtol"), math.nan))
    atol = num("stats.atol", float, _float(meta.get("solver.atol"), math.nan))
    return SolverStats(num("stats.steps", int, -1), num("stats.rejected", int, -1), num("stats.nfev", int, -1),
                       num("stats.elapsed_s", float, math.nan), rtol, atol)


def _float(text, default):
    try:
        return float(text)
    except (TypeError, ValueError):
        return default


def read_info(path: str | os.PathLike) -> Content:
    """The records of a recording (metadata, status, sample blocks) without building a Run.

    Truncated files are accepted (``truncated_at`` is set); damage raises `RecordingError`.
    """
    path = Path(path)
    with _open(path) as f:
        return scan(f, path, tolerate_truncation=True)
