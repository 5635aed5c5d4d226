"""Protobuf schemas of the gyroviz channels, and fast encoders/decoders of their wire format.

The message types are built at run time from a `FileDescriptorProto` rather than generated
by protoc: no build step, and no generated `_pb2` module tied to one protobuf runtime
version. The same descriptor set is stored in the MCAP Schema records, so Foxglove, Rerun
and `mcap_protobuf.decoder` decode the channels with the protobuf library.

gyroviz itself writes and reads the wire bytes directly with numpy: a packed ``repeated
double`` field is a tag, a varint length and raw little-endian float64 bytes, so a block of
thousands of samples is encoded by one `bytes.join` and decoded by `np.frombuffer`, about
50 times faster than going through message objects. The tests check that the protobuf
library decodes these bytes to the same values.
"""

from __future__ import annotations

import sys

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PACKAGE = "gyroviz"
FILE_NAME = "gyroviz/recording.proto"

_D = descriptor_pb2.FieldDescriptorProto
RATE_FIELDS = ("omega_z", "domega_z", "psi")
SENSOR_FIELDS = ("index", "tau", "t", "rate", "quadrature", "envelope", "rate_dps", "quadrature_dps")
# name -> fields (number, name, type, label)
MESSAGES: dict[str, list[tuple[int, str, int, int]]] = {
    # Full-resolution samples [start, start + len(tau)) of the run.
    "SampleBlock": [(1, "start", _D.TYPE_UINT64, _D.LABEL_OPTIONAL)]
    + [(i + 2, n, _D.TYPE_DOUBLE, _D.LABEL_REPEATED)
       for i, n in enumerate(("tau", "t", "phi", "dphi", "theta", "dtheta"))],
    # One decimated sample, for Foxglove plots (fixed64 keeps every message the same size).
    "Sample": [(1, "index", _D.TYPE_FIXED64, _D.LABEL_OPTIONAL)]
    + [(i + 2, n, _D.TYPE_DOUBLE, _D.LABEL_OPTIONAL)
       for i, n in enumerate(("tau", "t", "phi", "dphi", "theta", "dtheta"))],
    # Slow-flow envelope samples.
    "EnvelopeBlock": [(i + 1, n, _D.TYPE_DOUBLE, _D.LABEL_REPEATED)
                      for i, n in enumerate(("tau", "t", "a1", "a2", "Psi1", "Psi2"))],
    # The input rate at samples [start, start + len(omega_z)): omega_z(tau), its derivative and
    # the substrate's yaw psi(tau), nondimensional (rad per unit tau, rad).
    "RateBlock": [(1, "start", _D.TYPE_UINT64, _D.LABEL_OPTIONAL)]
    + [(i + 2, n, _D.TYPE_DOUBLE, _D.LABEL_REPEATED) for i, n in enumerate(RATE_FIELDS)],
    # The demodulated sensor output at the samples `index`: rate and quadrature channels and the
    # sense envelope |Z2| in rad of theta, and the rate and quadrature read in deg/s (empty when
    # the run was not calibrated).
    "SensorBlock": [(i + 1, n, _D.TYPE_DOUBLE, _D.LABEL_REPEATED) for i, n in enumerate(SENSOR_FIELDS)],
}
BLOCK_FIELDS = ("tau", "t", "phi", "dphi", "theta", "dtheta")
ENVELOPE_FIELDS = ("tau", "t", "a1", "a2", "Psi1", "Psi2")


def _file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    fd = descriptor_pb2.FileDescriptorProto(name=FILE_NAME, package=PACKAGE, syntax="proto3")
    for name, fields in MESSAGES.items():
        m = fd.message_type.add(name=name)
        for number, fname, ftype, label in fields:
            m.field.add(name=fname, number=number, type=ftype, label=label, json_name=fname)
    return fd


FILE_DESCRIPTOR = _file_descriptor()
# Schema record data: a FileDescriptorSet, as the MCAP protobuf profile asks.
SCHEMA_DATA: bytes = descriptor_pb2.FileDescriptorSet(file=[FILE_DESCRIPTOR]).SerializeToString()

_pool = descriptor_pool.DescriptorPool()
_pool.Add(FILE_DESCRIPTOR)


def message_class(name: str):
    """The protobuf message class of ``gyroviz.<name>`` (for tests and third-party readers)."""
    return message_factory.GetMessageClass(_pool.FindMessageTypeByName(f"{PACKAGE}.{name}"))


# Wire format -------------------------------------------------------------------------------
if sys.byteorder != "little":  # pragma: no cover - protobuf doubles are little-endian
    raise ImportError("gyroviz.recording needs a little-endian machine")


def varint(value: int) -> bytes:
    out = bytearray()
    while True:
        low, value = value & 0x7F, value >> 7
        if value:
            out.append(low | 0x80)
        else:
            out.append(low)
            return bytes(out)


def _packed_tag(number: int) -> bytes:
    return varint(number << 3 | 2)


_BLOCK_TAGS = [_packed_tag(i + 2) for i in range(len(BLOCK_FIELDS))]
_ENVELOPE_TAGS = [_packed_tag(i + 1) for i in range(len(ENVELOPE_FIELDS))]
_RATE_TAGS = [_packed_tag(i + 2) for i in range(len(RATE_FIELDS))]
_SENSOR_TAGS = [_packed_tag(i + 1) for i in range(len(SENSOR_FIELDS))]


def packed_pieces(tags: list[bytes], columns, head: bytes = b"") -> list[bytes | memoryview]:
    """`head` followed by packed double fields (tag, byte length, raw float64 bytes), as a
    list of buffers: the columns themselves, not copies, so the writer can send them as they are."""
    parts: list[bytes | memoryview] = [head]
    for tag, column in zip(tags, columns):
        data = memoryview(np.ascontiguousarray(column, dtype="<f8")).cast("B")  # type: ignore[arg-type]  # numpy arrays are buffers; the stubs lack __buffer__
        parts += (tag + varint(data.nbytes), data)
    return parts


def block_pieces(start: int, columns) -> list:
    """A SampleBlock as buffers: samples from index `start`, columns in `BLOCK_FIELDS` order."""
    return packed_pieces(_BLOCK_TAGS, columns, (b"\x08" + varint(start)) if start else b"")


def encode_envelope(columns) -> bytes:
    """An EnvelopeBlock, columns in `ENVELOPE_FIELDS` order."""
    return b"".join(packed_pieces(_ENVELOPE_TAGS, columns))


def rate_pieces(start: int, columns) -> list:
    """A RateBlock as buffers: samples from index `start`, columns in `RATE_FIELDS` order."""
    return packed_pieces(_RATE_TAGS, columns, (b"\x08" + varint(start)) if start else b"")


def encode_sensor(columns) -> bytes:
    """A SensorBlock, columns in `SENSOR_FIELDS` order (empty ones are left out, as protobuf does)."""
    kept = [(tag, c) for tag, c in zip(_SENSOR_TAGS, columns) if len(c)]
    return b"".join(packed_pieces([tag for tag, _ in kept], [c for _, c in kept]))


# Sample: fixed64 index + 6 doubles, every field present -> a fixed 63-byte record.
_SAMPLE_DTYPE = np.dtype([("tag1", "u1"), ("index", "<u8")]
                         + [x for i in range(6) for x in ((f"tag{i + 2}", "u1"), (f"v{i}", "<f8"))])
SAMPLE_SIZE = _SAMPLE_DTYPE.itemsize


def encode_samples(index: np.ndarray, columns) -> bytes:
    """Consecutive Sample messages of `SAMPLE_SIZE` bytes each (slice them to send)."""
    rec = np.empty(len(index), dtype=_SAMPLE_DTYPE)
    rec["tag1"] = 1 << 3 | 1  # fixed64
    rec["index"] = index
    for i, column in enumerate(columns):
        rec[f"tag{i + 2}"] = (i + 2) << 3 | 1  # double
        rec[f"v{i}"] = column
    return rec.tobytes()


class WireError(ValueError):
    """Bytes that are not the protobuf message they claim to be."""


def _read_varint(data: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        if pos >= len(data) or shift > 63:
            raise WireError("truncated or overlong varint")
        b = data[pos]
        pos += 1
        value |= (b & 0x7F) << shift
        if not b & 0x80:
            return value, pos
        shift += 7


def decode_fields(data: bytes) -> tuple[dict[int, int], dict[int, np.ndarray]]:
    """Scalars (varint / fixed64 fields, by number) and packed float64 arrays of a message.

    Packed fields repeated in one message are concatenated, as protobuf merges them.
    Unknown fixed32 fields are skipped; a malformed message raises `WireError`.
    """
    scalars: dict[int, int] = {}
    arrays: dict[int, list[np.ndarray]] = {}
    pos, end = 0, len(data)
    while pos < end:
        key, pos = _read_varint(data, pos)
        number, wire = key >> 3, key & 7
        if wire == 0:
            scalars[number], pos = _read_varint(data, pos)
        elif wire == 1:
            if pos + 8 > end:
                raise WireError("truncated fixed64 field")
            scalars[number] = int.from_bytes(data[pos:pos + 8], "little")
            pos += 8
        elif wire == 2:
            n, pos = _read_varint(data, pos)
            if pos + n > end or n % 8:
                raise WireError(f"field {number}: length {n} is not a whole number of doubles in the message")
            arrays.setdefault(number, []).append(np.frombuffer(data, "<f8", n // 8, pos))
            pos += n
        elif wire == 5:
            pos += 4
        else:
            raise WireError(f"unsupported wire type {wire} of field {number}")
    if pos != end:
        raise WireError("message runs past its end")
    return scalars, {k: v[0] if len(v) == 1 else np.concatenate(v) for k, v in arrays.items()}
