"""A small MCAP writer that hands the sample columns to the kernel without copying them.

mcap's own `Writer` copies every message three times (into the chunk buffer, into the
chunk record, into the output buffer) before the kernel write; on the default run those
copies were most of the recorder's cost. Here a chunk is a list of buffers — record
headers and the numpy columns themselves — CRC-checked piece by piece and written by one
`os.writev`; small pieces (message headers, decimated samples) are joined first, so that
a chunk of a thousand small messages costs a few CRC calls, not thousands. The message
indexes are packed here with numpy; the other small records (header, schemas, channels,
metadata, attachments, chunk indexes, statistics, footer) are serialised by
`mcap.records`, so their layout is the library's. Readers see a standard MCAP file:
chunked messages with message indexes, a summary with schemas, channels, statistics and
chunk / attachment / metadata indexes, summary offsets and a footer CRC.
"""

from __future__ import annotations

import os
import struct
import threading
from collections import defaultdict
from typing import Iterable, Sequence

import numpy as np

try:  # ISA-L's CRC-32 (the same polynomial) runs at ~17 GB/s, zlib's at ~2: 40 ms of the default run
    from isal.isal_zlib import crc32
except ImportError:  # pragma: no cover
    from zlib import crc32
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)

MAGIC = b"\x89MCAP0\r\n"
# opcode, record length, message start / end time, uncompressed size, CRC, compression "" (u32 length), records length
_CHUNK_HEAD = struct.Struct("<BQQQQIIQ")
# opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
# opcode, record length, channel id, length of the (log time, offset) pairs
_INDEX_HEAD = struct.Struct("<BQHI")
_IOV_MAX = 1024
_SMALL = 4096  # bytes: pieces below this are copied together rather than written in place

# A message to put in a chunk: (channel id, log time ns, sequence, buffers of its data).
Message = tuple[int, int, int, Sequence]


def create_exclusive(path) -> int:
    """A new file, failing with FileExistsError if `path` exists (no race with other writers)."""
    return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)


class McapWriter:
    """Write an MCAP file on the open descriptor `fd` (the writer closes it).

    Every record reaches the kernel when it is added, so a killed process loses only what
    was not yet handed to `add_chunk`. A helper thread runs `os.fdatasync` every
    `SYNC_EVERY` bytes: it waits for the disk with the GIL released, and the final `fsync`
    of `finish` finds little left to do.
    """

    SYNC_EVERY = 16 << 20

    def __init__(self, fd: int, library: str, compression: str = "") -> None:
        self._fd, self.pos, self._unsynced = fd, 0, 0
        self.compression = compression
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunks: list[ChunkIndex] = []
        self._metadata: list[MetadataIndex] = []
        self._attachments: list[AttachmentIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._span: list[int] = []  # [first, last] message log time
        self._wake = threading.Event()
        self._closing = False
        self._thread = threading.Thread(target=self._sync, name="gyroviz-mcap-sync", daemon=True)
        self._thread.start()
        self._write([MAGIC])
        self._record(Header(profile="", library=library))

    # Writing ------------------------------------------------------------------------------
    def _write(self, buffers: list) -> None:
        views = [memoryview(b).cast("B") for b in buffers]
        n = sum(v.nbytes for v in views)
        i = 0
        while i < len(views):
            done = os.writev(self._fd, views[i:i + _IOV_MAX])
            while i < len(views) and done >= views[i].nbytes:  # a short write goes on where it stopped
                done -= views[i].nbytes
                i += 1
            if done:
                views[i] = views[i][done:]
        self.pos += n
        self._unsynced += n
        if self._unsynced > self.SYNC_EVERY:
            self._unsynced = 0
            self._wake.set()

    def _record(self, record) -> tuple[int, int]:
        """Serialise one record with mcap.records; (offset, length)."""
        b = RecordBuilder()
        record.write(b)
        offset = self.pos
        self._write([b.end()])
        return offset, self.pos - offset

    def _sync(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            if self._closing:
                return
            try:
                os.fdatasync(self._fd)
            except OSError:
                pass  # the final fsync reports it

    # Records ------------------------------------------------------------------------------
    def add_schema(self, name: str, data: bytes, encoding: str = "protobuf") -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._record(schema)
        return schema.id

    def add_channel(self, topic: str, schema_id: int, metadata: dict | None = None,
                    encoding: str = "protobuf") -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=encoding,
                          schema_id=schema_id, metadata=dict(metadata or {}))
        self._channels.append(channel)
        self._record(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict) -> None:
        offset, length = self._record(Metadata(name=name, metadata=data))
        self._metadata.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int = 0,
                       create_time: int = 0) -> None:
        offset, length = self._record(Attachment(create_time=create_time, log_time=log_time, name=name,
                                                 media_type=media_type, data=data))
        self._attachments.append(AttachmentIndex(offset=offset, length=length, create_time=create_time,
                                                 log_time=log_time, data_size=len(data), name=name,
                                                 media_type=media_type))

    def add_chunk(self, messages: Iterable[Message]) -> None:
        """One uncompressed chunk of `messages` and its message indexes.

        The buffers of each message (bytes, or C-contiguous arrays) are written as they are:
        no copy, the chunk CRC computed over them in place.
        """
        buffers: list = [b""]
        small: list = []  # consecutive small pieces, joined into one buffer: one CRC call, one iovec
        size = 0
        index: dict[int, list[tuple[int, int]]] = defaultdict(list)
        times = []
        for channel, log_time, sequence, pieces in messages:
            pieces = [p if isinstance(p, bytes) else memoryview(p).cast("B") for p in pieces]
            n = sum(map(len, pieces))
            small.append(_MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + n, channel, sequence, log_time, log_time))
            index[channel].append((log_time, size))
            for p in pieces:
                if len(p) < _SMALL:
                    small.append(p)
                else:
                    buffers += (b"".join(small), p)
                    small = []
            size += _MESSAGE_HEAD.size + n
            times.append(log_time)
            self._counts[channel] += 1
        if not times:
            return
        buffers.append(b"".join(small))
        crc = 0
        for p in buffers:
            crc = crc32(p, crc)
        if self.compression and size >= _SMALL * 16:  # small chunks (views, scene) gain nothing
            return self._add_compressed(buffers, size, crc, index, times)
        start, end = min(times), max(times)
        self._span = [min(self._span[0], start), max(self._span[1], end)] if self._span else [start, end]
        buffers[0] = _CHUNK_HEAD.pack(Opcode.CHUNK, 40 + size, start, end, size, crc, 0, size)
        chunk_start, chunk_length = self.pos, _CHUNK_HEAD.size + size
        indexes, offsets = [], {}  # the message indexes follow the chunk, in the same system call
        at = chunk_start + chunk_length
        for channel, records in index.items():
            body = np.asarray(records, dtype="<u8").tobytes()  # (log time, offset) pairs
            offsets[channel] = at
            indexes += (_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(body), channel, len(body)), body)
            at += _INDEX_HEAD.size + len(body)
        indexes = b"".join(indexes)
        self._write([*buffers, indexes])
        self._chunks.append(ChunkIndex(message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
                                       chunk_length=chunk_length, message_index_offsets=offsets,
                                       message_index_length=len(indexes), compression="",
                                       compressed_size=size, uncompressed_size=size))

    def _add_compressed(self, buffers: list, size: int, crc: int, index, times) -> None:
        """The chunk of `buffers` (records, `size` bytes, CRC `crc`) compressed; the message
        index offsets stay offsets into the uncompressed records, as MCAP has them."""
        if self.compression == "zstd":
            import zstandard

            c = zstandard.ZstdCompressor(level=1).compressobj()
            data = b"".join([*(c.compress(p) for p in buffers[1:]), c.flush()])
        else:
            import lz4.frame

            c = lz4.frame.LZ4FrameCompressor()
            data = b"".join([c.begin(), *(c.compress(p) for p in buffers[1:]), c.flush()])
        name = self.compression.encode()
        head = struct.pack("<BQQQQII", Opcode.CHUNK, 8 + 8 + 8 + 4 + 4 + len(name) + 8 + len(data),
                           min(times), max(times), size, crc, len(name)) + name + struct.pack("<Q", len(data))
        self._emit(head, data, index, times, size, len(data))

    def _emit(self, head: bytes, data, index, times, size: int, stored: int) -> None:
        start, end = min(times), max(times)
        self._span = [min(self._span[0], start), max(self._span[1], end)] if self._span else [start, end]
        chunk_start, chunk_length = self.pos, len(head) + stored
        indexes, offsets = [], {}
        at = chunk_start + chunk_length
        for channel, records in index.items():
            body = np.asarray(records, dtype="<u8").tobytes()
            offsets[channel] = at
            indexes += (_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(body), channel, len(body)), body)
            at += _INDEX_HEAD.size + len(body)
        indexes = b"".join(indexes)
        self._write([head, data, indexes])
        self._chunks.append(ChunkIndex(message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
                                       chunk_length=chunk_length, message_index_offsets=offsets,
                                       message_index_length=len(indexes), compression=self.compression,
                                       compressed_size=stored, uncompressed_size=size))

    def counts_by_topic(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        topics = {c.id: c.topic for c in self._channels}
        out: dict[str, int] = {}
        for cid, n in self._counts.items():
            out[topics[cid]] = out.get(topics[cid], 0) + n
        return out

    # Closing ------------------------------------------------------------------------------
    def finish(self) -> None:
        """Data end, summary (schemas, channels, statistics, indexes, offsets), footer; fsync."""
        self._record(DataEnd(data_section_crc=0))
        summary_start = self.pos
        b = RecordBuilder()
        offsets = []
        stats = Statistics(message_count=sum(self._counts.values()), schema_count=len(self._schemas),
                           channel_count=len(self._channels), attachment_count=len(self._attachments),
                           metadata_count=len(self._metadata), chunk_count=len(self._chunks),
                           message_start_time=self._span[0] if self._span else 0,
                           message_end_time=self._span[1] if self._span else 0,
                           channel_message_counts=dict(self._counts))
        for opcode, records in ((Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
                                (Opcode.STATISTICS, [stats]), (Opcode.CHUNK_INDEX, self._chunks),
                                (Opcode.ATTACHMENT_INDEX, self._attachments), (Opcode.METADATA_INDEX, self._metadata)):
            start = b.count
            for record in records:
                record.write(b)
            if b.count > start:
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                             group_length=b.count - start))
        offset_start = summary_start + b.count
        for o in offsets:
            o.write(b)
        summary = b.end()
        footer = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=0).write(footer)
        head = footer.end()[:-4]  # the footer's CRC covers the summary and the footer up to the CRC itself
        crc = crc32(head, crc32(summary))
        self._write([summary, head, struct.pack("<I", crc), MAGIC])
        os.fsync(self._fd)

    def close(self) -> None:
        if self._thread is not None:
            self._closing = True
            self._wake.set()
            self._thread.join()
            self._thread = None
            os.close(self._fd)
