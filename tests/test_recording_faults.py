"""Recordings under damage and faults: every record the reader depends on is verified, cuts
anywhere are recovered, live files are left alone, bad files and bad options give one line;
and what keeps the disk in check: compression, sizes in `list`, `clean`, `export`."""

from __future__ import annotations

import argparse
import errno
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import textwrap
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from gyroviz.cli import main
from gyroviz.core.simulate import simulate
from gyroviz.errors import ParameterError, RecordingError
from gyroviz.presets import get_preset
from gyroviz.recording import Recorder, channels, list_recordings, load, recover, schema
from gyroviz.recording.reader import MAGIC

TAU_END = 2.0e4  # ~100k samples: four chunks


def bits(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)


def record(out, name, tau_end=TAU_END, compression=""):
    params = get_preset("paper").params
    solver = {"tau_end": tau_end, "samples_per_period": 32, "rtol": 1e-10, "atol": 1e-14}
    options = {"compression": compression} if compression else {}
    with Recorder(out, name, params=params, preset="paper", solver=solver, config={"test": True}, **options) as recorder:
        run = simulate(params, tau_end, callback=recorder.on_samples)
        recorder.finish(run)
    return recorder.path, run


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    return record(tmp_path_factory.mktemp("rec"), "paper-f")


def same_samples(got, run, n=None):
    n = len(run) if n is None else n
    assert len(got.run) == n
    for k in ("tau", "phi", "dphi", "theta", "dtheta"):
        np.testing.assert_array_equal(bits(getattr(got.run, k)), bits(getattr(run, k)[:n]), err_msg=k)


def flipped(path: Path, out: Path, needle: bytes, offset: int = 1, nth: int = 0) -> Path:
    """A copy of `path` with one bit flipped in the `nth` occurrence of `needle`."""
    data = bytearray(path.read_bytes())
    pos = -1
    for _ in range(nth + 1):
        pos = data.index(needle, pos + 1)
    data[pos + offset] ^= 0x01
    out.write_bytes(bytes(data))
    return out


def footer_of(data: bytes) -> tuple[int, Footer]:
    at = len(data) - len(MAGIC) - 29
    opcode, _, start, offsets, crc = struct.unpack("<BQQQI", data[at:at + 29])
    assert opcode == Opcode.FOOTER
    return at, Footer(summary_start=start, summary_offset_start=offsets, summary_crc=crc)


# 1. Channel and Schema records ---------------------------------------------------------------------
@pytest.mark.parametrize("needle", [b"\x10\x00\x00\x00/gyroviz/samples", b"\x13\x00\x00\x00gyroviz.SampleBlock"])
def test_a_flipped_byte_in_the_samples_channel_or_schema_is_damage_and_recover_saves_every_sample(
        recorded, tmp_path, needle):
    path, run = recorded
    bad = flipped(path, tmp_path / "bad.mcap", needle, offset=9)  # the data section's record (the first one)
    with pytest.raises(RecordingError, match="is damaged: the channel record of /gyroviz/samples"):
        load(bad)
    (row,) = list_recordings(tmp_path)
    assert row.status == "damaged" and not row.complete and "channel record" in row.message
    assert main(["replay", str(bad), "--headless", "--no-response"]) == 1
    got = load(recover(bad))  # the sealed metadata still says which channel holds the samples
    assert got.state == "recovered" and bad.exists()
    same_samples(got, run)


def test_the_status_sample_count_is_checked(recorded, tmp_path, monkeypatch):
    """A status that counts more samples than the file holds (a block lost without a trace) is damage."""
    from gyroviz.recording import writer

    real = channels.sealed
    monkeypatch.setattr(writer.channels, "sealed", lambda m: real({**m, "samples": "99"} if "status" in m else m))
    params = get_preset("paper").params
    with Recorder(tmp_path, "short", params=params, solver={"tau_end": 200.0, "samples_per_period": 32}) as recorder:
        recorder.finish(simulate(params, 200.0, callback=recorder.on_samples))
    with pytest.raises(RecordingError, match="samples could be read, its status counts 99"):
        load(recorder.path)


# 4. config.json, the status record, the metadata seal ------------------------------------------------
@pytest.mark.parametrize("needle, offset, says", [
    (b"config.json", 2, "config.json attachment is missing"),
    (channels.META_STATUS.encode(), 9, "closing 'gyroviz.status' record is missing"),
    (b"\x05\x00\x00\x00crc32", 5, "not a gyroviz recording"),  # the gyroviz metadata's seal key
    (b"\x05\x00\x00\x00crc32", 5, "'gyroviz.status' metadata has lost its seal"),
])
def test_one_flipped_byte_cannot_drop_the_config_the_status_or_the_seal(recorded, tmp_path, needle, offset, says):
    path, _ = recorded
    nth = 1 if "status" in says and "seal" in says else 0
    bad = flipped(path, tmp_path / "bad.mcap", needle, offset=offset, nth=nth)
    with pytest.raises(RecordingError, match=says):
        load(bad)
    (row,) = list_recordings(tmp_path)
    assert not row.complete and row.status == "damaged"


# 2. A cut inside the closing records ------------------------------------------------------------------
@pytest.mark.parametrize("where", ["data_end", "in_data_end", "summary", "footer", "magic"])
def test_a_cut_inside_the_closing_records_is_recovered_with_every_sample(recorded, tmp_path, where):
    path, run = recorded
    data = path.read_bytes()
    at, footer = footer_of(data)
    cut = {"data_end": footer.summary_start - 13, "in_data_end": footer.summary_start - 5,
           "summary": footer.summary_start + 60, "footer": at + 10, "magic": len(data) - 1}[where]
    part = tmp_path / "cut.mcap.part"  # as a disk that fills while the file is closed leaves it
    part.write_bytes(data[:cut])
    with pytest.raises(RecordingError, match="truncated"):
        load(part)
    (row,) = list_recordings(tmp_path)
    assert row.status == "killed"
    out = recover(part)
    got = load(out)
    assert out == tmp_path / "cut.mcap" and got.state == "recovered" and not part.exists()
    assert got.status["original_status"] == "complete"
    same_samples(got, run)


# 3. A live recording -------------------------------------------------------------------------------
LIVE = textwrap.dedent("""
    import sys
    import numpy as np
    from gyroviz.presets import get_preset
    from gyroviz.recording import Recorder
    params = get_preset("paper").params
    with Recorder(sys.argv[1], "live", params=params, preset="paper") as recorder:
        n = 3 * 32768
        tau = np.arange(n) * 0.2
        recorder.on_samples(0, 2 * 32768, tau, np.ones((4, n)))
        print("written", flush=True)
        sys.stdin.readline()
""")


def test_recover_list_and_clean_leave_a_live_recording_alone(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", LIVE, str(tmp_path)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "written"
        part = tmp_path / "live.mcap.part"
        size = part.stat().st_size
        with pytest.raises(RecordingError, match=f"still being written by PID {proc.pid}"):
            recover(part)
        with pytest.raises(RecordingError, match=f"still being written by PID {proc.pid}"):
            load(part)
        (row,) = list_recordings(tmp_path)
        assert row.live and row.pid == proc.pid and f"PID {proc.pid}" in row.message
        assert main(["clean", str(tmp_path), "--incomplete", "--yes"]) == 0
        assert part.exists() and part.stat().st_size == size and not (tmp_path / "live.mcap").exists()
    finally:
        proc.communicate("\n", timeout=30)
    assert proc.returncode == 0
    got = load(tmp_path / "live.mcap.part")  # closed as unfinished by its writer: no longer live
    assert got.state == "unfinished" and len(got.run) == 2 * 32768


def test_a_recording_open_in_this_process_is_live_too(tmp_path):
    params = get_preset("paper").params
    with Recorder(tmp_path, "here", params=params) as recorder:
        (row,) = list_recordings(tmp_path)
        assert row.live and row.pid == os.getpid()
        recorder.finish(simulate(params, 100.0, callback=recorder.on_samples))
    (row,) = list_recordings(tmp_path)
    assert row.complete and not row.live


# 5. Footer offsets ------------------------------------------------------------------------------------
@pytest.mark.parametrize("field, value", [("summary_start", 1 << 40), ("summary_start", 3),
                                          ("summary_offset_start", 1 << 50)])
def test_a_bad_footer_offset_is_one_bad_row_and_the_samples_are_recovered(recorded, tmp_path, field, value):
    path, run = recorded
    data = bytearray(path.read_bytes())
    at, _ = footer_of(bytes(data))
    pos = at + 9 + (8 if field == "summary_offset_start" else 0)
    data[pos:pos + 8] = struct.pack("<Q", value)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    (tmp_path / "good.mcap").write_bytes(path.read_bytes())
    with pytest.raises(RecordingError, match=f"footer's {field} {value} points outside"):
        load(bad)
    rows = {r.path.name: r for r in list_recordings(tmp_path)}
    assert rows["bad.mcap"].status == "damaged" and rows["good.mcap"].complete
    same_samples(load(recover(bad)), run)


# MCAP files written here, record by record -------------------------------------------------------------
def _rec(record, pad: bool = False) -> bytes:
    b = RecordBuilder()
    record.write(b)
    out = b.end()
    if pad and not isinstance(record, Message):  # extra bytes, which readers must skip (MCAP allows
        # records to grow; a Message's data runs to its end, so it has none)
        length = struct.unpack("<Q", out[1:9])[0]
        out = out[:1] + struct.pack("<Q", length + 4) + out[9:] + b"\x01\x02\x03\x04"
    return out


def mcap_file(records, features: set[str], compression: str = "") -> bytes:
    """An MCAP file of `records` (Schema, Channel, Message, Metadata, Attachment) with the
    features of the MCAP conformance suite: ch (a chunk), mx (message indexes), chx (chunk
    index), st (statistics), sum (a summary: schemas and channels repeated with rsh / rch),
    ax / mdx (attachment / metadata indexes), pad (extra bytes in every record)."""
    pad = "pad" in features
    out = bytearray(MAGIC + _rec(Header(profile="", library=""), pad))
    chunk_records, index, chunk_times = bytearray(), {}, []
    attach_idx, meta_idx, counts = [], [], {}
    for r in records:
        if isinstance(r, Message):
            counts[r.channel_id] = counts.get(r.channel_id, 0) + 1
        if "ch" in features and isinstance(r, (Schema, Channel, Message)):
            if isinstance(r, Message):
                index.setdefault(r.channel_id, []).append((r.log_time, len(chunk_records)))
                chunk_times.append(r.log_time)
            chunk_records += _rec(r, pad)
            continue
        at = len(out)
        out += _rec(r, pad)
        if isinstance(r, Attachment) and "ax" in features:
            attach_idx.append(AttachmentIndex(offset=at, length=len(out) - at, log_time=r.log_time,
                                              create_time=r.create_time, data_size=len(r.data), name=r.name,
                                              media_type=r.media_type))
        if isinstance(r, Metadata) and "mdx" in features:
            meta_idx.append(MetadataIndex(offset=at, length=len(out) - at, name=r.name))
    chunk_idx = []
    if "ch" in features:
        data = bytes(chunk_records)
        stored = data
        if compression == "zstd":
            import zstandard
            stored = zstandard.ZstdCompressor().compress(data)
        chunk = Chunk(compression=compression, data=stored, message_start_time=min(chunk_times, default=0),
                      message_end_time=max(chunk_times, default=0), uncompressed_crc=zlib.crc32(data),
                      uncompressed_size=len(data))
        start = len(out)
        out += _rec(chunk, pad)
        length = len(out) - start
        offsets = {}
        if "mx" in features:
            for cid, entries in index.items():
                offsets[cid] = len(out)
                out += _rec(MessageIndex(channel_id=cid, records=entries), pad)
        if "chx" in features:
            chunk_idx.append(ChunkIndex(message_start_time=chunk.message_start_time,
                                        message_end_time=chunk.message_end_time, chunk_start_offset=start,
                                        chunk_length=length, message_index_offsets=offsets,
                                        message_index_length=len(out) - start - length, compression=compression,
                                        compressed_size=len(stored), uncompressed_size=len(data)))
    out += _rec(DataEnd(data_section_crc=0), pad)
    summary_start = len(out) if "sum" in features or "st" in features else 0
    groups = []

    def group(opcode, items):
        if items:
            s = len(out)
            for item in items:
                out.extend(_rec(item, pad))
            groups.append(SummaryOffset(group_opcode=opcode, group_start=s, group_length=len(out) - s))

    if summary_start:
        if "rsh" in features:
            group(Opcode.SCHEMA, [r for r in records if isinstance(r, Schema)])
        if "rch" in features:
            group(Opcode.CHANNEL, [r for r in records if isinstance(r, Channel)])
        if "st" in features:
            msgs = [r for r in records if isinstance(r, Message)]
            group(Opcode.STATISTICS, [Statistics(
                message_count=len(msgs), schema_count=sum(isinstance(r, Schema) for r in records),
                channel_count=sum(isinstance(r, Channel) for r in records),
                attachment_count=sum(isinstance(r, Attachment) for r in records),
                metadata_count=sum(isinstance(r, Metadata) for r in records), chunk_count=len(chunk_idx) or
                int("ch" in features), message_start_time=min((m.log_time for m in msgs), default=0),
                message_end_time=max((m.log_time for m in msgs), default=0), channel_message_counts=counts)])
        group(Opcode.CHUNK_INDEX, chunk_idx)
        group(Opcode.ATTACHMENT_INDEX, attach_idx)
        group(Opcode.METADATA_INDEX, meta_idx)
    offset_start = len(out) if summary_start and "sum" in features else 0
    if offset_start:
        for g in groups:
            out.extend(_rec(g, pad))
    head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start)
    crc = zlib.crc32(head, zlib.crc32(bytes(out[summary_start:])) if summary_start else 0)
    return bytes(out + head + struct.pack("<I", crc) + MAGIC)


def conformance_records(kind: str) -> list:
    schema_ = Schema(id=1, name="Example", encoding="c", data=b"\x04\x05\x06")
    channel = Channel(id=1, schema_id=1, topic="example", message_encoding="a", metadata={"foo": "bar"})
    message = Message(channel_id=1, sequence=10, log_time=2, publish_time=1, data=b"\x01\x02\x03")
    return {
        "NoData": [],
        "OneMessage": [schema_, channel, message],
        "OneSchemalessMessage": [Channel(id=1, schema_id=0, topic="example", message_encoding="a", metadata={}),
                                 message],
        "TenMessages": [schema_, channel, *[Message(channel_id=1, sequence=i, log_time=i, publish_time=i,
                                                    data=bytes([i])) for i in range(10)]],
        "OneMetadata": [Metadata(name="myMetadata", metadata={"foo": "bar"})],
        "OneAttachment": [Attachment(log_time=2, create_time=1, name="myFile", media_type="application/octet-stream",
                                     data=b"\x01\x02\x03")],
    }[kind]


CONFORMANCE = [("TenMessages", f) for f in ("", "ch", "ch-mx", "ch-mx-chx", "ch-chx-st-sum", "st", "st-sum",
                                             "rch-rsh-st-sum", "ch-mx-chx-pad-rch-rsh-st-sum", "pad", "ch-pad",
                                             "ch-mx-pad-st")] \
    + [(k, f) for k in ("NoData", "OneMessage", "OneSchemalessMessage", "OneMetadata", "OneAttachment")
       for f in ("", "pad-st-sum", "ch-mx-chx-rch-rsh-st-sum")] \
    + [("OneMetadata", "mdx-st-sum"), ("OneAttachment", "ax-pad-st-sum")]


@pytest.mark.parametrize("kind, features", CONFORMANCE)
def test_mcap_conformance_files_are_read_correctly_or_refused_in_one_line(tmp_path, kind, features, capsys):
    """Valid MCAP files that are not gyroviz recordings: the mcap library reads them, and
    every gyroviz command says in one line that they are not recordings (never 'damaged')."""
    records = conformance_records(kind)
    path = tmp_path / f"{kind}-{features or 'plain'}.mcap"
    path.write_bytes(mcap_file(records, set(features.split("-")) - {""}))
    if not {"pad", "ch"} <= set(features.split("-")):  # (mcap's Python reader misreads padded chunk records)
        with open(path, "rb") as f:  # the file is valid: the mcap library's own streaming reader reads it
            got = [m.data for *_, m in NonSeekingReader(f, validate_crcs=True).iter_messages()]
        assert got == [r.data for r in records if isinstance(r, Message)]
    with pytest.raises(RecordingError, match="not a gyroviz recording") as err:
        load(path)
    assert "\n" not in str(err.value) and "damaged" not in str(err.value)
    (row,) = list_recordings(tmp_path)
    assert row.status == "damaged" and "not a gyroviz recording" in row.message
    with pytest.raises(RecordingError, match="not a gyroviz recording"):
        recover(path)
    capsys.readouterr()
    assert main(["replay", str(path), "--save", str(tmp_path / "x.rrd"), "--no-response"]) == 1
    assert main(["recover", str(path)]) == 1
    err_lines = capsys.readouterr().err.strip().splitlines()
    assert len(err_lines) == 2 and all("not a gyroviz recording" in line for line in err_lines)
    assert not (tmp_path / "x.rrd").exists() and sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def _without_summary(data: bytes) -> bytes:
    _, footer = footer_of(data)
    head = struct.pack("<BQQQ", Opcode.FOOTER, 20, 0, 0)
    return data[:footer.summary_start] + head + struct.pack("<I", zlib.crc32(head)) + MAGIC


# 9. No summary section -----------------------------------------------------------------------------------
def test_a_recording_without_a_summary_section_loads_complete(recorded, tmp_path):
    path, run = recorded
    bare = tmp_path / "bare.mcap"
    bare.write_bytes(_without_summary(path.read_bytes()))
    with open(bare, "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages(topics=[channels.TOPIC_SAMPLES])) > 0
    got = load(bare)
    assert got.complete
    same_samples(got, run)
    (row,) = list_recordings(tmp_path)
    assert row.complete and row.samples == len(run)


# 6. Lookalikes ----------------------------------------------------------------------------------------------
def _lookalike(recorded, changes: dict, seal: bool) -> bytes:
    path, run = recorded
    meta = dict(load(path).metadata)
    meta.update(changes)
    meta.pop("config_crc32", None)  # no config attachment here, and one channel
    meta["channels"] = f"1={channels.TOPIC_SAMPLES}=gyroviz.SampleBlock={zlib.crc32(schema.SCHEMA_DATA)}"
    meta = channels.sealed(meta) if seal else meta
    sch = Schema(id=1, name="gyroviz.SampleBlock", encoding="protobuf", data=schema.SCHEMA_DATA)
    ch = Channel(id=1, schema_id=1, topic=channels.TOPIC_SAMPLES, message_encoding="protobuf", metadata={})
    block = b"".join(bytes(p) for p in schema.block_pieces(0, [c[:100] for c in
                                                              (run.tau, run.t, run.phi, run.dphi, run.theta, run.dtheta)]))
    status = Metadata(name=channels.META_STATUS, metadata=channels.sealed({"status": "complete", "samples": "100"}))
    return mcap_file([Metadata(name=channels.META_RUN, metadata=meta), sch, ch,
                      Message(channel_id=1, sequence=0, log_time=0, publish_time=0, data=block), status],
                     {"ch", "mx", "chx", "st", "sum"})


@pytest.mark.parametrize("changes, seal, says", [
    ({"params.omega1": "0"}, False, "not a gyroviz recording"),
    ({"params.sigma": "-1"}, False, "not a gyroviz recording"),
    ({"solver.samples_per_period": "abc"}, False, "not a gyroviz recording"),
    ({"params.omega1": "0"}, True, "omega1=0.0 is not allowed"),
    ({"solver.samples_per_period": "0"}, True, "samples_per_period='0'"),
    ({"solver.samples_per_period": "abc"}, True, "samples_per_period='abc'"),
])
def test_lookalike_metadata_is_one_clear_line_everywhere(recorded, tmp_path, changes, seal, says, capsys):
    odd = tmp_path / "odd.mcap"
    odd.write_bytes(_lookalike(recorded, changes, seal))
    (tmp_path / "good.mcap").write_bytes(recorded[0].read_bytes())
    rows = {r.path.name: r for r in list_recordings(tmp_path)}
    assert rows["odd.mcap"].status == "damaged" and says in rows["odd.mcap"].message and rows["good.mcap"].complete
    with pytest.raises(RecordingError, match=says.replace("(", r"\(")):
        load(odd)
    capsys.readouterr()
    assert main(["recover", str(odd)]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "odd-recovered.mcap").exists()  # an unsealed file is never re-sealed as genuine


# 7. FIFOs and devices ------------------------------------------------------------------------------------------
def test_a_fifo_or_a_device_is_refused_at_once(tmp_path):
    fifo = tmp_path / "x.mcap"
    os.mkfifo(fifo)
    code = ("import sys; from gyroviz.recording import load, recover\n"
            "for f in (load, recover):\n"
            "    try: f(sys.argv[1])\n"
            "    except Exception as e: print(type(e).__name__, e)\n")
    for target, says in ((fifo, "is a FIFO"), ("/dev/zero", "is a device")):
        out = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, timeout=60)
        lines = out.stdout.strip().splitlines()
        assert len(lines) == 2 and all(line.startswith("RecordingError") and says in line for line in lines), out
    assert list_recordings(tmp_path) == []


def test_config_files_that_block_run_on_or_nest_deeply_get_one_line(tmp_path):
    fifo = tmp_path / "params.toml"
    os.mkfifo(fifo)
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    big = tmp_path / "big.toml"
    big.write_text("# padding\n" * 200_000)
    for target, says in ((fifo, "is a FIFO"), ("/dev/zero", "is a device"), (deep, "nests too deeply"),
                         (big, "larger than 1 MiB")):
        out = subprocess.run([sys.executable, "-m", "gyroviz", "simulate", "--config", str(target)],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and says in out.stderr and len(out.stderr.strip().splitlines()) == 1, out


# 8. zstd bombs -----------------------------------------------------------------------------------------------------
BOMB = textwrap.dedent("""
    import sys
    from gyroviz.recording import load
    try:
        load(sys.argv[1])
    except Exception as e:
        print(type(e).__name__, e)
    # this process's own peak (ru_maxrss would count the forking parent's memory)
    print(next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")) // 1024)
""")


def test_a_zstd_chunk_that_declares_a_huge_size_is_refused_without_the_memory(recorded, tmp_path):
    import zstandard

    path, _ = recorded
    meta = Metadata(name=channels.META_RUN, metadata=channels.sealed(load(path).metadata))
    c = zstandard.ZstdCompressor().compressobj(size=512 << 20)  # 512 MiB of zeros: 16 kB of zstd
    zeros = bytes(1 << 20)
    stored = b"".join([*(c.compress(zeros) for _ in range(512)), c.flush()])
    chunk = Chunk(compression="zstd", data=stored, message_start_time=0, message_end_time=0,
                  uncompressed_crc=0, uncompressed_size=512 << 20)
    bomb = tmp_path / "bomb.mcap"
    bomb.write_bytes(MAGIC + _rec(Header(profile="", library="")) + _rec(meta) + _rec(chunk)
                     + _rec(DataEnd(data_section_crc=0)))
    out = subprocess.run([sys.executable, "-c", BOMB, str(bomb)], capture_output=True, text=True, timeout=120)
    said, peak_mb = out.stdout.strip().splitlines()
    assert said.startswith("RecordingError") and "MiB" in said, said
    assert int(peak_mb) < 400, f"peak {peak_mb} MB"


def test_a_message_declaring_more_than_its_chunk_is_damage(recorded, tmp_path):
    import zstandard

    path, _ = recorded
    data = _rec(Message(channel_id=1, sequence=0, log_time=0, publish_time=0, data=b"xyz"))
    data = data[:1] + struct.pack("<Q", 2 << 30) + data[9:]  # 2 GiB
    chunk = Chunk(compression="zstd", data=zstandard.ZstdCompressor().compress(data), message_start_time=0,
                  message_end_time=0, uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
    meta = load(path).metadata
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(MAGIC + _rec(Header(profile="", library="")) + _rec(Metadata(name=channels.META_RUN,
                                                                                 metadata=channels.sealed(meta)))
                    + _rec(chunk) + _rec(DataEnd(data_section_crc=0)) + struct.pack("<BQQQ", Opcode.FOOTER, 20, 0, 0)
                    + b"\0\0\0\0" + MAGIC)
    with pytest.raises(RecordingError, match="declares 2,147,483,648 bytes, past the chunk's end"):
        load(bad)


# Compression -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_compressed_chunks_round_trip_bit_exact_and_read_in_the_mcap_library(tmp_path, compression, recorded):
    path, run = record(tmp_path, f"c-{compression}", compression=compression)
    got = load(path)
    assert got.complete
    same_samples(got, run)
    with open(path, "rb") as f:
        reader = make_reader(f)
        kinds = {ci.compression for ci in reader.get_summary().chunk_indexes}
        blocks = [schema.decode_fields(m.data)[1][4] for _, _, m in reader.iter_messages(topics=[channels.TOPIC_SAMPLES])]
    assert compression in kinds
    np.testing.assert_array_equal(bits(np.concatenate(blocks)), bits(run.phi))
    assert path.stat().st_size < recorded[0].stat().st_size


# 10. Names ----------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, says", [("a" * 246, "at most 200"), ("abc\n", "not allowed"), ("a b", "not allowed")])
def test_names_too_long_or_with_a_newline_are_refused_before_any_file(tmp_path, name, says, capsys):
    with pytest.raises(ParameterError, match=says):
        Recorder(tmp_path, name, params=get_preset("paper").params)
    assert main(["simulate", "--record", "--tau-end", "100", "--name", name, "--out", str(tmp_path)]) == 2
    assert "Traceback" not in capsys.readouterr().err and list(tmp_path.iterdir()) == []


# 11. --save, list and recover errors -----------------------------------------------------------------------------
def test_save_under_a_file_or_an_unwritable_place_is_one_line(tmp_path):
    from gyroviz.viewer.sink import open_sink

    (tmp_path / "afile").write_text("x")
    for target, says in ((tmp_path / "afile" / "x.rrd", "is not a folder"),
                         (Path("/proc/gyroviz-none/x.rrd"), "cannot create /proc/gyroviz-none")):
        with pytest.raises(RecordingError, match=says):
            open_sink(argparse.Namespace(save=str(target)), "n", say=lambda s: None)


def test_list_of_an_unreadable_folder_is_one_line(tmp_path, monkeypatch):
    def denied(self):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "iterdir", denied)
    with pytest.raises(RecordingError, match="cannot be listed: Permission denied"):
        list_recordings(tmp_path)


def test_recover_on_a_full_disk_is_one_line_and_changes_nothing(recorded, tmp_path, monkeypatch):
    from gyroviz.recording import mcapfile

    path, _ = recorded
    data = path.read_bytes()
    part = tmp_path / "k.mcap.part"
    part.write_bytes(data[: len(data) // 2])
    calls = {"n": 0}
    real = os.writev

    def full(fd, buffers):
        calls["n"] += 1
        if calls["n"] > 5:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, buffers)

    monkeypatch.setattr(mcapfile.os, "writev", full)
    with pytest.raises(RecordingError, match="No space left on device"):
        recover(part)
    monkeypatch.undo()
    assert part.read_bytes() == data[: len(data) // 2] and sorted(p.name for p in tmp_path.iterdir()) == ["k.mcap.part"]


# 12. omega1 --------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sets, tau_end, says", [(["omega1=1e-8"], "2000", "omega1=1e-08 is not allowed"),
                                                 (["omega1=1"], "1e11", "nanosecond log times")])
def test_a_time_span_the_log_times_cannot_hold_is_refused_before_any_file(tmp_path, capsys, sets, tau_end, says):
    argv = ["simulate", "--record", "--name", "w", "--out", str(tmp_path), "--tau-end", tau_end]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert says in err and len(err.strip().splitlines()) == 1
    assert not tmp_path.exists() or list(tmp_path.iterdir()) == []
    with pytest.raises(ParameterError, match="omega1"):
        get_preset("paper").params.replace(omega1=1e-8)


# 13. --serve-for and the orphaned server ------------------------------------------------------------------------
@pytest.mark.parametrize("value", ["nan", "-5", "0", "inf", "abc"])
def test_serve_for_must_be_a_finite_positive_number(value, capsys):
    for cmd in (["run", "--serve"], ["view", "x.rrd"]):
        with pytest.raises(SystemExit) as exit_:
            main([*cmd, "--serve-for", value])
        assert exit_.value.code == 2
        assert "a finite number of seconds > 0" in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


SERVER = textwrap.dedent("""
    import sys, time
    from gyroviz.viewer.sink import start_web_server
    server, url, web = start_web_server("127.0.0.1", int(sys.argv[1]), int(sys.argv[2]))
    print(server.pid, flush=True)
    time.sleep(600)
""")


def test_the_web_server_stops_when_gyroviz_is_killed(tmp_path):
    grpc, web = _free_port(), _free_port()
    proc = subprocess.Popen([sys.executable, "-c", SERVER, str(grpc), str(web)], stdout=subprocess.PIPE, text=True)
    server = int(proc.stdout.readline())
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            os.kill(server, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        os.kill(server, signal.SIGKILL)
        pytest.fail("the rerun server outlived the process that started it")
    with socket.socket() as s:  # its port is free again
        s.bind(("127.0.0.1", grpc))


# 14. A run refused for its options leaves no file ----------------------------------------------------------------
def test_a_run_refused_for_its_options_leaves_no_part_and_the_name_stays_free(tmp_path, capsys):
    argv = ["simulate", "--record", "--name", "big", "--out", str(tmp_path)]
    assert main([*argv, "--tau-end", "1e12"]) == 1  # a streamed recording larger than any disk
    assert "GB free" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    assert main([*argv, "--tau-end", "200"]) == 0
    assert load(tmp_path / "big.mcap").complete


# Disk use: list, clean, export, view -------------------------------------------------------------------------------
def test_list_shows_sizes_viewer_files_and_parts_of_both_kinds(recorded, tmp_path, capsys):
    path, _ = recorded
    (tmp_path / "a.mcap").write_bytes(path.read_bytes())
    (tmp_path / "a.rrd").write_bytes(b"x" * 3000)
    (tmp_path / "b.rrd.part").write_bytes(b"x" * 10)
    data = path.read_bytes()
    (tmp_path / "c.mcap.part").write_bytes(data[: len(data) // 2])
    rows = {r.path.name: r for r in list_recordings(tmp_path)}
    assert {k: (r.kind, r.status, r.size) for k, r in rows.items()} == {
        "a.mcap": ("mcap", "complete", len(data)), "a.rrd": ("rrd", "viewer", 3000),
        "b.rrd.part": ("rrd", "unfinished", 10), "c.mcap.part": ("mcap", "killed", len(data) // 2)}
    assert main(["list", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"{len(data) / 1e6:.1f} MB" in out and "b.rrd.part" in out and "INCOMPLETE (unfinished)" in out
    assert "2 recordings" in out and "2 viewer files" in out


def test_clean_is_a_dry_run_unless_asked_and_removes_only_what_is_asked(recorded, tmp_path, capsys):
    path, _ = recorded
    old = time.time() - 40 * 86400
    for name in ("old.mcap", "old.rrd", "new.mcap"):
        (tmp_path / name).write_bytes(path.read_bytes() if name.endswith(".mcap") else b"r" * 100)
    data = path.read_bytes()
    (tmp_path / "dead.mcap.part").write_bytes(data[:5000])
    for name in ("old.mcap", "old.rrd"):
        os.utime(tmp_path / name, (old, old))
    every = sorted(p.name for p in tmp_path.iterdir())
    assert main(["clean", str(tmp_path)]) == 2
    assert "say what to remove" in capsys.readouterr().err
    assert main(["clean", str(tmp_path), "--rrd"]) == 0
    assert "would remove 1 file" in capsys.readouterr().out and sorted(p.name for p in tmp_path.iterdir()) == every
    assert main(["clean", str(tmp_path), "--incomplete", "--yes"]) == 0
    assert not (tmp_path / "dead.mcap.part").exists()
    # the recordings' dates are in their metadata (both made now): only the .rrd is older than 30 days
    assert main(["clean", str(tmp_path), "--older-than", "30d", "--yes"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new.mcap", "old.mcap"]
    assert main(["clean", str(tmp_path), "--keep-last", "1", "--yes"]) == 0
    assert len(list(tmp_path.iterdir())) == 1
    assert main(["clean", str(tmp_path), "--older-than", "soon"]) == 2
    assert "--older-than 'soon' is not allowed" in capsys.readouterr().err


@pytest.mark.parametrize("fmt", ["csv", "parquet", "npz"])
def test_export_writes_every_sample_exactly(recorded, tmp_path, fmt):
    path, run = recorded
    src = tmp_path / "r.mcap"
    src.write_bytes(path.read_bytes())
    assert main(["export", str(src), "--format", fmt]) == 0
    out = tmp_path / f"r.{fmt}"
    if fmt == "csv":
        import csv

        with open(out) as f:
            rows = list(csv.reader(f))
        assert rows[0] == ["tau", "t", "phi", "dphi", "theta", "dtheta"]
        cols = {k: np.array([float(r[i]) for r in rows[1:]]) for i, k in enumerate(rows[0])}
    elif fmt == "parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(out)
        cols = {k: table[k].to_numpy() for k in table.column_names}
        assert json.loads(table.schema.metadata[b"gyroviz"])["metadata"]["params.c1"] == repr(run.params.c1)
    else:
        z = np.load(out)
        cols = {k: z[k] for k in ("tau", "t", "phi", "dphi", "theta", "dtheta")}
        assert json.loads(str(z["info"]))["status"]["status"] == "complete"
    for k in ("tau", "t", "phi", "dphi", "theta", "dtheta"):
        np.testing.assert_array_equal(bits(cols[k]), bits(getattr(run, k)), err_msg=k)
    assert main(["export", str(src), "--format", fmt]) == 1  # never overwritten


def test_run_without_a_viewer_writes_only_the_mcap_and_view_rebuilds_the_rrd(tmp_path, monkeypatch, capsys):
    from rerun.chunk import RrdReader

    from gyroviz.cli import rebuild

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["run", "--tau-end", "2000", "--name", "h", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.mcap"]
    assert f"gyroviz view {tmp_path / 'h.mcap'}" in capsys.readouterr().out
    rrd = rebuild.rrd_for(tmp_path / "h.mcap", say=lambda s: None)
    assert rrd == tmp_path / "h.rrd"
    entities = {str(c.entity_path) for c in RrdReader(rrd).store().stream().to_chunks()}
    assert "/world/substrate/gimbal/plate" in entities and "/plots/phi/phi" in entities
    assert rebuild.rrd_for(tmp_path / "h.mcap") == rrd  # kept: not drawn again
