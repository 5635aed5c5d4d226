"""`load`: a gyroviz recording back as a Run (bit-exact), its envelope, parameters and metadata.

Every file is read linearly with the mcap `StreamReader`, CRC checks on: chunk CRCs, the
summary CRC, the sealed gyroviz metadata and the configuration attachment. Any defect is
one `RecordingError` naming the file and what is wrong — never silently wrong data.
"""

from __future__ import annotations

import json
import math
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import EndOfFile, InvalidMagic, McapError, RecordLengthLimitExceeded
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema, Statistics
from mcap.stream_reader import CRCValidationError, StreamReader

from gyroviz.core.params import PARAM_NAMES, Params
from gyroviz.core.simulate import Run, SolverStats
from gyroviz.errors import GyrovizError, RecordingError
from gyroviz.recording import layout, schema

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
    """

    path: Path
    run: Run
    envelope: Any
    params: Params
    metadata: dict
    status: dict
    config: dict = field(repr=False)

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
    scene: Message | None = None
    footer: Footer | None = None
    truncated_at: int | None = None                   # byte offset, with tolerate_truncation or salvage
    damage: str = ""                                  # what broke the read off, with salvage
    counts: dict = field(default_factory=dict)        # channel id -> messages read
    statistics: Statistics | None = None              # the summary's
    problem: str = ""

    def recording(self, path: Path) -> Recording:
        meta = self.metadata
        params = params_from_metadata(meta, path)
        tau, y = self.samples(path)
        spp = int(meta.get("solver.samples_per_period") or round(params.drive_period / (tau[1] - tau[0]))) \
            if len(tau) > 1 else int(meta.get("solver.samples_per_period", 32))
        stats = _stats(self.status, meta)
        run = Run(tau, y[0], y[1], y[2], y[3], params, meta.get("model", "cubic"), spp, stats)
        return Recording(path, run, self.envelope_object(params), params, dict(meta), dict(self.status),
                         self.config or {})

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
            try:
                from gyroviz.core.slowflow import Envelope
            except ImportError:
                Envelope = None
            if Envelope is not None:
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
    is damage, never truncation. After the footer, the messages read are checked against
    the summary's counts, since the mcap reader skips a record whose opcode is damaged.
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
        for record in StreamReader(f, validate_crcs=True, record_size_limit=size).records:
            _take(content, record, path)
            if not isinstance(record, (Message, Channel, Schema)):  # those come from inside chunks
                last_good = f.tell()
    except (EndOfFile, CRCValidationError, InvalidMagic, McapError, struct.error, ValueError,
            UnicodeDecodeError, RuntimeError, KeyError, IndexError, MemoryError) as exc:
        if isinstance(exc, RecordingError):  # found by _take: a bad metadata CRC, bad protobuf...
            if salvage and str(exc).startswith(f"{path}: is damaged: "):
                return damaged("damaged: " + str(exc).removeprefix(f"{path}: is damaged: "))
            raise
        # a record longer than what is left of the file: cut off (RecordLengthLimitExceeded)
        at_end = f.tell() >= size or isinstance(exc, (EndOfFile, RecordLengthLimitExceeded))
        if at_end and content.footer is None and not whole:
            if tolerate_truncation:
                content.truncated_at = last_good
                return content
            where = (f"it ends after byte {size} without its summary and footer" if last_good >= size
                     else f"it ends inside a record after byte {last_good} of {size}")
            raise RecordingError(f"{path}: is truncated: {where} (a writer that was killed?); "
                                 f"'gyroviz recover {path}' rebuilds what it holds") from None
        return damaged(f"damaged near byte {f.tell()} of {size}: {_describe(exc)}")
    if content.footer is None:  # pragma: no cover - the reader stops only at a footer
        raise RecordingError(f"{path}: is truncated: no footer")
    try:
        _check_summary_crc(f, content.footer, size, path)
        _check_counts(content, path)
    except RecordingError as exc:
        last_good = size
        return damaged(str(exc).removeprefix(f"{path}: is "))
    if not content.metadata:
        raise RecordingError(f"{path}: is an MCAP file but not a gyroviz recording (no '{layout.META_RUN}' metadata)")
    return content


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


def _take(c: Content, record, path: Path) -> None:
    if isinstance(record, Schema):
        c.schemas[record.id] = record
    elif isinstance(record, Channel):
        c.channels[record.id] = record
        if record.topic == layout.TOPIC_ENVELOPE:
            c.envelope_channel = record
    elif isinstance(record, Message):
        channel = c.channels.get(record.channel_id)
        if channel is None:
            raise RecordingError(f"{path}: is damaged: a message on unknown channel {record.channel_id}")
        c.counts[record.channel_id] = c.counts.get(record.channel_id, 0) + 1
        if channel.topic == layout.TOPIC_SAMPLES:
            scalars, arrays = _decode(record.data, path, channel.topic)
            c.blocks.append((scalars.get(1, 0), arrays, record))
            if any(len(arrays.get(k, ())) != len(arrays.get(2, ())) for k in range(2, 8)):
                raise RecordingError(f"{path}: is damaged: a sample block with columns of unequal length")
        elif channel.topic == layout.TOPIC_SCENE:
            c.scene = record
        elif channel.topic == layout.TOPIC_ENVELOPE:
            c.envelope.append(_decode(record.data, path, channel.topic)[1])
    elif isinstance(record, Metadata):
        if record.name in (layout.META_RUN, layout.META_STATUS):
            meta = dict(record.metadata)
            if "crc32" in meta and str(layout.seal(meta)) != meta["crc32"]:
                raise RecordingError(f"{path}: is damaged: the '{record.name}' metadata fails its CRC check")
            meta.pop("crc32", None)
            if record.name == layout.META_RUN:
                c.metadata = meta
            else:
                c.status = meta
    elif isinstance(record, Attachment) and record.name == layout.CONFIG_ATTACHMENT:
        want = c.metadata.get("config_crc32")
        if want is not None and str(zlib.crc32(record.data)) != want:
            raise RecordingError(f"{path}: is damaged: the {layout.CONFIG_ATTACHMENT} attachment fails its CRC check")
        c.config_bytes = record.data
        try:
            c.config = json.loads(record.data)
        except ValueError:
            raise RecordingError(f"{path}: is damaged: {layout.CONFIG_ATTACHMENT} is not valid JSON") from None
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
    if not footer.summary_crc:
        return
    footer_start = size - len(MAGIC) - (FOOTER_BYTES + 8)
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
            self.f = open(self.path, "rb", buffering=1 << 20)
        except FileNotFoundError:
            raise RecordingError(f"{self.path}: does not exist") from None
        except IsADirectoryError:
            raise RecordingError(f"{self.path}: is a directory, not an MCAP recording") from None
        except OSError as exc:
            raise RecordingError(f"{self.path}: cannot be read: {exc.strerror or exc}") from None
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
