"""MCAP recordings: bit-exact round trip (through the mcap library's own reader too), the
decimated channels, refusal of damaged files, kill + recover, no overwriting, listing."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import gyroviz
from gyroviz.core.kinematics import orientations
from gyroviz.core.simulate import simulate
from gyroviz.core.slowflow import slow_flow
from gyroviz.errors import ParameterError, RecordingError, SimulationError
from gyroviz.presets import get_preset
from gyroviz.recording import Recorder, channels, list_recordings, load, recover

TAU_END = 2.0e4  # ~100k samples: several chunks, 0.1 s of integration


def bits(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)


def record(out, name=None, preset="paper", tau_end=TAU_END, **changes):
    params = get_preset(preset).params.replace(**changes) if changes else get_preset(preset).params
    solver = {"tau_end": tau_end, "samples_per_period": 32, "rtol": 1e-10, "atol": 1e-14}
    with Recorder(out, name, params=params, preset=preset, solver=solver, config={"test": True}) as recorder:
        run = simulate(params, tau_end, callback=recorder.on_samples)
        recorder.finish(run, slow_flow(params, float(run.tau[-1])))
    return recorder.path, run


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec")
    path, run = record(out, "paper-a")
    return path, run


def test_round_trip_through_the_mcap_library(recorded):
    """The mcap library's reader (CRC checks on) + protobuf decoding give the run bit for bit."""
    path, run = recorded
    cols = {k: [] for k in ("tau", "t", "phi", "dphi", "theta", "dtheta")}
    starts = []
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _, _channel, _message, decoded in reader.iter_decoded_messages(topics=[channels.TOPIC_SAMPLES]):
            starts.append(decoded.start)
            for k in cols:
                cols[k].append(np.array(getattr(decoded, k)))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert starts == sorted(starts) and starts[0] == 0
    for k in ("tau", "phi", "dphi", "theta", "dtheta"):
        np.testing.assert_array_equal(bits(np.concatenate(cols[k])), bits(getattr(run, k)), err_msg=k)
    np.testing.assert_array_equal(bits(np.concatenate(cols["t"])), bits(run.t))
    # parameters as exact float reprs
    for k, v in run.params.to_dict().items():
        assert float(meta["gyroviz"][f"params.{k}"]) == v
    assert meta["gyroviz.status"]["status"] == "complete"
    assert int(meta["gyroviz.status"]["samples"]) == len(run)


def test_message_indexes_point_at_their_messages(recorded):
    """Every chunk index's message-index offsets, and every message-index entry, resolve to the
    record they name, parsed by the mcap library's own StreamReader."""
    import io

    from mcap.records import Message, MessageIndex
    from mcap.stream_reader import StreamReader

    def record_at(data, offset):
        return next(StreamReader(io.BytesIO(data[offset:]), skip_magic=True, emit_chunks=True).records)

    path, _ = recorded
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    entries = 0
    for ci in summary.chunk_indexes:
        chunk = record_at(data, ci.chunk_start_offset)
        assert ci.message_index_offsets, "a chunk without message indexes"
        for channel, offset in ci.message_index_offsets.items():
            index = record_at(data, offset)
            assert isinstance(index, MessageIndex) and index.channel_id == channel
            for log_time, at in index.records:
                message = record_at(chunk.data, at)
                assert isinstance(message, Message) and message.channel_id == channel
                assert message.log_time == log_time
                entries += 1
        assert ci.message_index_offsets and max(ci.message_index_offsets.values()) < ci.chunk_start_offset \
            + ci.chunk_length + ci.message_index_length
    assert entries == summary.statistics.message_count


def test_load_gives_the_run_back_bit_exact(recorded):
    path, run = recorded
    recording = gyroviz.load(path)  # the public lazy name
    for k in ("tau", "phi", "dphi", "theta", "dtheta", "t"):
        np.testing.assert_array_equal(bits(getattr(recording.run, k)), bits(getattr(run, k)), err_msg=k)
    assert recording.run.stats == run.stats
    assert recording.params == run.params and recording.run.model == run.model
    assert recording.run.samples_per_period == run.samples_per_period
    assert recording.complete and recording.preset == "paper" and recording.name == "paper-a"
    assert recording.config["config"] == {"test": True} and recording.config["params"] == run.params.to_dict()
    # the envelope is the slow flow of the same parameters, computed again here
    env = slow_flow(run.params, float(run.tau[-1]))
    np.testing.assert_array_equal(recording.envelope.a1, env.a1)
    np.testing.assert_array_equal(recording.envelope.phase2, env.phase2)
    # derived quantities work on the loaded run
    assert recording.run.steady_state(periods=100).a1 == run.steady_state(periods=100).a1


def test_decimated_channels_decode_with_the_protobuf_classes(recorded):
    path, run = recorded
    plot, tfs = [], []
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _, channel, message, m in reader.iter_decoded_messages(topics=[channels.TOPIC_PLOT, channels.TOPIC_TF,
                                                                             channels.TOPIC_SCENE]):
            if channel.topic == channels.TOPIC_PLOT:
                plot.append((m.index, m.tau, m.phi, m.theta, message.log_time))
            elif channel.topic == channels.TOPIC_TF:
                tfs.append(m)
            else:
                scene = m
    idx = np.array([p[0] for p in plot])
    stride = channels.strobe_stride(len(run), 32)
    assert stride % 32 == 1 and len(idx) <= channels.MAX_FRAMES
    np.testing.assert_array_equal(idx, np.arange(0, len(run), stride))
    assert [p[2] for p in plot] == run.phi[idx].tolist()
    assert [p[4] for p in plot] == [channels.ns(x) for x in run.t[idx]]
    o = orientations(run.params.omega_z * run.tau[idx], run.phi[idx], run.theta[idx])
    assert [[t.child_frame_id for t in m.transforms] for m in tfs[:1]] == [["substrate", "gimbal", "plate"]]
    q = np.array([[[t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w] for t in m.transforms] for m in tfs])
    np.testing.assert_array_equal(q[:, 1], o.gimbal_local)
    np.testing.assert_array_equal(q[:, 2], o.plate_local)
    assert {e.frame_id for e in scene.entities} == {"substrate", "gimbal", "plate"}
    assert all(e.models[0].data[:4] == b"glTF" for e in scene.entities)


def test_rerun_mcap_import_yields_the_gimbal_and_plate_transforms(recorded, tmp_path):
    from rerun.chunk import RrdReader

    path, run = recorded
    exe = Path(sys.executable).with_name("rerun")
    rrd = tmp_path / "a.rrd"
    subprocess.run([str(exe), "mcap", "convert", str(path), "-o", str(rrd)], check=True, capture_output=True)
    frames: dict[str, list] = {}
    for chunk in RrdReader(rrd).store().stream().to_chunks():
        if chunk.entity_path == channels.TOPIC_TF and not chunk.is_static:
            rb = chunk.to_record_batch()
            stamps = rb.column("timestamp").cast("int64").to_pylist()
            for stamp, child, q in zip(stamps, rb.column("Transform3D:child_frame").to_pylist(),
                                       rb.column("Transform3D:quaternion").to_pylist()):
                frames.setdefault(child[0], []).append((stamp, q[0]))
    assert {"gimbal", "plate"} <= set(frames)
    idx = np.arange(0, len(run), channels.strobe_stride(len(run), 32))
    o = orientations(run.params.omega_z * run.tau[idx], run.phi[idx], run.theta[idx])
    for body, want in (("gimbal", o.gimbal_local), ("plate", o.plate_local)):
        got = sorted(frames[body])
        assert [s for s, _ in got] == [channels.ns(x) for x in run.t[idx]]
        np.testing.assert_allclose(np.array([q for _, q in got]), want, atol=1e-7)  # Rerun keeps float32


@pytest.mark.parametrize("where", ["chunk", "metadata", "summary"])
def test_flipped_bytes_give_a_clear_error(recorded, tmp_path, where):
    path, run = recorded
    data = bytearray(path.read_bytes())
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if where == "chunk":
        pos = data.index(run.phi[20000:20001].tobytes()) + 3  # inside phi's floats in a chunk
        assert any(ci.chunk_start_offset < pos < ci.chunk_start_offset + ci.chunk_length for ci in summary.chunk_indexes)
    elif where == "metadata":
        pos = data.index(b"3.98e-05") + 2  # c1 = 3.98e-05 -> 3.9?e-05
    else:
        pos = len(data) - 100
    data[pos] ^= 0x10
    bad = tmp_path / f"bad-{where}.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="damaged") as err:
        load(bad)
    assert str(bad) in str(err.value) and "damaged" in str(err.value)
    if where == "chunk":
        assert "CRC" in str(err.value)
        # what the check protects against: the library without CRC checks returns wrong samples
        with open(bad, "rb") as f:
            reader = make_reader(f, validate_crcs=False, decoder_factories=[DecoderFactory()])
            samples = reader.iter_decoded_messages(topics=[channels.TOPIC_SAMPLES])
            phi = np.concatenate([np.array(m.phi) for *_, m in samples])
        assert len(phi) == len(run) and not np.array_equal(phi, run.phi)


def test_recover_saves_the_samples_before_a_damaged_chunk_and_keeps_the_file(recorded, tmp_path):
    path, run = recorded
    data = bytearray(path.read_bytes())
    pos = data.index(run.phi[70000:70001].tobytes()) + 3  # in the third chunk of samples
    data[pos] ^= 0x10
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="gyroviz recover"):
        load(bad)
    out = recover(bad)
    assert out == tmp_path / "bad-recovered.mcap" and bad.exists()  # the damaged file is kept
    got = load(out)
    assert not got.complete and got.state == "recovered" and "damaged near byte" in got.status["message"]
    # every sample before the damaged chunk (the one holding sample 70000), none from it on
    before = 70000 // channels.CHUNK_SAMPLES * channels.CHUNK_SAMPLES
    assert before > 0 and len(got.run) == before
    for k in ("tau", "phi", "dphi", "theta", "dtheta"):
        np.testing.assert_array_equal(bits(getattr(got.run, k)), bits(getattr(run, k)[:before]), err_msg=k)
    assert got.params == run.params
    with pytest.raises(RecordingError, match="nothing to recover"):
        recover(out)


def _chunk_holding(path: Path, data: bytes, needle: bytes):
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    pos = data.index(needle)
    return next(ci for ci in chunks if ci.chunk_start_offset <= pos < ci.chunk_start_offset + ci.chunk_length)


@pytest.mark.parametrize("damage, says, kept_samples", [
    ("length", "RecordLengthLimitExceeded", "before"),  # a whole file with a bad length: damage, not a cut
    ("opcode", "could be read, the summary counts", "before"),  # the mcap reader skips such a record
    ("summary", "summary section fails its CRC", "all"),
    ("first", "holds no complete sample block", None),
])
def test_damage_anywhere_is_reported_and_recover_never_loses_the_file(recorded, tmp_path, damage, says, kept_samples):
    path, run = recorded
    data = bytearray(path.read_bytes())
    hit = _chunk_holding(path, bytes(data), run.phi[70000:70001].tobytes())  # the third chunk of samples
    if damage == "length":
        data[hit.chunk_start_offset + 1:hit.chunk_start_offset + 9] = (10**12).to_bytes(8, "little")
    elif damage == "opcode":
        data[hit.chunk_start_offset] = 0x7F
    elif damage == "summary":
        data[len(data) - 200] ^= 0x10
    else:
        first = _chunk_holding(path, bytes(data), run.phi[100:101].tobytes())
        data[first.chunk_start_offset + first.chunk_length // 2] ^= 0x01
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="damaged") as err:
        load(bad)
    assert "truncated" not in str(err.value)
    info = next(i for i in list_recordings(tmp_path) if i.path == bad)
    assert not info.complete and info.status == "damaged"
    if kept_samples is None:
        with pytest.raises(RecordingError, match=says):
            recover(bad)
        assert not (tmp_path / "bad-recovered.mcap").exists()
    else:
        got = load(recover(bad))
        assert says in got.status["message"] and bad.exists()  # a damaged file is never removed
        n = len(run) if kept_samples == "all" else 70000 // channels.CHUNK_SAMPLES * channels.CHUNK_SAMPLES
        assert len(got.run) == n
        np.testing.assert_array_equal(bits(got.run.dtheta), bits(run.dtheta[:n]))


def test_truncated_empty_and_foreign_files_give_one_clear_error(recorded, tmp_path):
    path, _ = recorded
    data = path.read_bytes()
    cases = {"trunc.mcap": data[: len(data) // 2], "tail.mcap": data[:-5], "empty.mcap": b"",
             "text.mcap": b"hello, this is not MCAP at all\n" * 3, "magic.mcap": data[:8]}
    expect = {"trunc.mcap": "truncated", "tail.mcap": "truncated", "empty.mcap": "empty",
              "text.mcap": "not an MCAP file", "magic.mcap": "truncated"}
    for name, blob in cases.items():
        p = tmp_path / name
        p.write_bytes(blob)
        with pytest.raises(RecordingError, match=re.escape(str(p))) as err:
            load(p)
        msg = str(err.value)
        assert str(p) in msg and expect[name] in msg, msg
        assert "\n" not in msg
    with pytest.raises(RecordingError, match="does not exist"):
        load(tmp_path / "missing.mcap")
    with pytest.raises(RecordingError, match="is a directory"):
        load(tmp_path)


def test_never_overwrites_and_names_are_unique(tmp_path):
    params = get_preset("paper").params
    first, _ = record(tmp_path, "same", tau_end=200.0)
    before = first.read_bytes()
    with pytest.raises(RecordingError, match="already exists"):
        Recorder(tmp_path, "same", params=params)  # refused before anything is simulated
    assert first.read_bytes() == before
    a = Recorder(tmp_path, params=params, preset="paper")
    (tmp_path / f"{a.name}.mcap").write_bytes(b"taken")
    b = Recorder(tmp_path, params=params, preset="paper")
    assert b.name == f"{a.name}-2" and b.name.startswith("paper-")
    with pytest.raises(ParameterError, match=r"name='\.\./escape' is not allowed"):
        Recorder(tmp_path, "../escape", params=params)


def test_an_exception_in_the_block_leaves_a_closed_part(tmp_path):
    params = get_preset("paper").params
    handed = []
    with (pytest.raises(SimulationError, match="stop here"),
          Recorder(tmp_path, "boom", params=params, preset="paper") as recorder):
        def cb(start, stop, tau, y):
            recorder.on_samples(start, stop, tau, y)
            handed.append(stop)
            if stop > 20000:
                raise SimulationError("stop here")
        simulate(params, TAU_END, callback=cb)
    assert not (tmp_path / "boom.mcap").exists() and recorder.part_path.exists()
    got = load(recorder.part_path)
    assert not got.complete and got.state == "failed" and "stop here" in got.status["message"]
    assert len(got.run) == handed[-1]  # every sample handed over before the error
    assert got.envelope is None


def test_a_failure_in_the_views_leaves_every_sample_handed_over_once(tmp_path, monkeypatch):
    """The samples of a chunk are written before its views: if the views fail, closing the
    recording must not write those samples a second time."""
    from gyroviz.recording import foxglove_scene

    real, calls = foxglove_scene.frame_transforms, []

    def failing(*a):
        calls.append(1)
        if len(calls) == 2:
            raise MemoryError("no memory for the views")
        return real(*a)

    monkeypatch.setattr(foxglove_scene, "frame_transforms", failing)
    params = get_preset("paper").params
    handed = []
    with (pytest.raises(MemoryError, match="no memory for the views"),
          Recorder(tmp_path, "views", params=params, preset="paper", solver={"samples_per_period": 32}) as recorder):
        def cb(start, stop, tau, y):
            handed.append(stop)
            recorder.on_samples(start, stop, tau, y)

        simulate(params, TAU_END, callback=cb)
    got = load(recorder.part_path)
    assert got.state == "failed" and "MemoryError" in got.status["message"]
    # load refuses repeated blocks; every sample handed over is there, the failing call's too
    n = len(got.run)
    assert n == handed[-1] >= 2 * channels.CHUNK_SAMPLES  # the second chunk's views failed
    np.testing.assert_array_equal(bits(got.run.phi), bits(simulate(params, TAU_END).phi[:n]))


def test_closing_waits_for_samples_being_written_on_another_thread(tmp_path, monkeypatch):
    import threading
    import time

    real, writing = channels.write_samples, threading.Event()

    def slow(*a):
        writing.set()
        time.sleep(0.3)
        real(*a)

    monkeypatch.setattr(channels, "write_samples", slow)
    params = get_preset("paper").params
    run = simulate(params, TAU_END)
    y = np.stack([run.phi, run.dphi, run.theta, run.dtheta])
    with Recorder(tmp_path, "race", params=params, solver={"samples_per_period": 32}) as recorder:
        writer = threading.Thread(target=recorder.on_samples, args=(0, channels.CHUNK_SAMPLES, run.tau, y))
        writer.start()
        assert writing.wait(10)  # on_samples is inside the slow write
        recorder.abort("interrupted", "Ctrl-C while writing")
        writer.join()
    got = load(recorder.part_path)
    assert got.state == "interrupted" and len(got.run) == channels.CHUNK_SAMPLES
    np.testing.assert_array_equal(bits(got.run.theta), bits(run.theta[:channels.CHUNK_SAMPLES]))


def test_a_write_that_hangs_is_not_waited_for_forever_and_nothing_is_published(tmp_path, monkeypatch):
    import threading

    from gyroviz.recording import writer

    real, writing, release = channels.write_samples, threading.Event(), threading.Event()

    def hung(*a):
        writing.set()
        release.wait(30)  # a stuck disk
        real(*a)

    monkeypatch.setattr(channels, "write_samples", hung)
    monkeypatch.setattr(writer, "CLOSE_WAIT", 0.2)
    params = get_preset("paper").params
    run = simulate(params, TAU_END)
    y = np.stack([run.phi, run.dphi, run.theta, run.dtheta])
    recorder = Recorder(tmp_path, "hung", params=params, solver={"samples_per_period": 32}).open()
    t = threading.Thread(target=recorder.on_samples, args=(0, len(run), run.tau, y))
    t.start()
    assert writing.wait(10)
    with pytest.raises(RecordingError, match=r"still being written after 0.2 s"):
        recorder.finish(run)
    assert recorder.part_path.exists() and not recorder.path.exists() and recorder.status == "failed"
    release.set()
    t.join()


def test_on_samples_refuses_a_time_grid_that_changes_length(tmp_path):
    params = get_preset("paper").params
    with Recorder(tmp_path, "grid", params=params) as recorder:
        tau, y = np.arange(10.0), np.zeros((4, 10))
        recorder.on_samples(0, 5, tau, y)
        with pytest.raises(ParameterError, match="tau of 8 samples is not allowed: the first call's had 10"):
            recorder.on_samples(5, 8, tau[:8], y[:, :8])
        recorder.abort("failed", "test")


KILLED = textwrap.dedent("""
    import sys
    from gyroviz.core.simulate import simulate
    from gyroviz.presets import get_preset
    from gyroviz.recording import Recorder
    params = get_preset("paper").params
    with Recorder(sys.argv[1], "killed", params=params, preset="paper", solver={"samples_per_period": 32}) as recorder:
        def cb(start, stop, tau, y):
            recorder.on_samples(start, stop, tau, y)
            print(stop, flush=True)
        simulate(params, 4e5, callback=cb)
        recorder.finish(None)
""")


def test_sigkill_leaves_a_part_that_recover_turns_into_a_recording(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", KILLED, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    reported = 0
    for line in proc.stdout:
        reported = int(line)
        if reported >= 250_000:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    part = tmp_path / "killed.mcap.part"
    assert part.exists() and not (tmp_path / "killed.mcap").exists()
    with pytest.raises(RecordingError, match="truncated"):
        load(part)
    out = recover(part)
    assert out == tmp_path / "killed.mcap" and not part.exists()
    got = load(out)
    assert not got.complete and got.state == "recovered"
    n = len(got.run)
    # everything but at most the chunk being filled (whole chunks of CHUNK_SAMPLES samples)
    assert reported - channels.CHUNK_SAMPLES < n <= reported and n % channels.CHUNK_SAMPLES == 0
    ref = simulate(get_preset("paper").params, 4e5)  # independent full run
    for k in ("tau", "phi", "dphi", "theta", "dtheta"):
        np.testing.assert_array_equal(bits(getattr(got.run, k)), bits(getattr(ref, k)[:n]), err_msg=k)
    with pytest.raises(RecordingError, match="nothing to recover"):
        recover(out)


def test_list_shows_complete_and_incomplete(tmp_path):
    record(tmp_path, "done", tau_end=2000.0)
    record(tmp_path, "small", preset="paper-small-damping", tau_end=1000.0)
    params = get_preset("paper").params
    with pytest.raises(KeyboardInterrupt), Recorder(tmp_path, "stopped", params=params, preset="paper") as recorder:
        recorder.on_samples(0, 2, np.array([0.0, 0.1]), np.zeros((4, 2)))
        raise KeyboardInterrupt
    data = (tmp_path / "done.mcap").read_bytes()
    (tmp_path / "cut.mcap.part").write_bytes(data[: len(data) // 2])
    (tmp_path / "junk.mcap").write_bytes(b"junk")
    flipped = bytearray(data)
    with open(tmp_path / "done.mcap", "rb") as f:
        first = make_reader(f).get_summary().chunk_indexes[0]
    flipped[first.chunk_start_offset + first.chunk_length // 2] ^= 0x01  # inside the first chunk: its CRC fails
    (tmp_path / "flip.mcap").write_bytes(bytes(flipped))
    infos = {i.path.name.split(".mcap")[0]: i for i in list_recordings(tmp_path)}
    assert infos["done"].complete and infos["done"].samples == len(simulate(params, 2000.0))
    assert infos["small"].complete and infos["small"].preset == "paper-small-damping"
    assert infos["small"].params["c1"] == 2.2e-5
    assert not infos["stopped"].complete and infos["stopped"].status == "interrupted"
    assert not infos["cut"].complete and infos["cut"].status == "killed"
    assert infos["junk"].status == "damaged"
    assert infos["flip"].status == "damaged" and "CRC" in infos["flip"].message  # never listed as complete
    from gyroviz.cli import main

    out = subprocess.run([sys.executable, "-m", "gyroviz", "list", str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 0
    rows = [line for line in out.stdout.splitlines() if line.startswith(("done.mcap ", "cut.mcap.part ", "stopped."))]
    assert len(rows) == 3  # done, the cut copy of it, and stopped
    assert sum(r.rstrip().endswith("  complete") for r in rows) == 1
    assert any("INCOMPLETE (killed)" in r for r in rows) and any("INCOMPLETE (interrupted)" in r for r in rows)
    assert "junk.mcap: damaged" in out.stdout
    assert main(["list", str(tmp_path / "nope")]) != 0


def test_simulate_record_cli(tmp_path):
    cmd = [sys.executable, "-m", "gyroviz", "simulate", "--tau-end", "2000", "--record", "--out", str(tmp_path),
           "--name", "cli", "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    recording = load(s["recording"])
    assert recording.complete and len(recording.run) == s["samples"] and recording.run.stats.nfev == s["nfev"]
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode != 0 and "already exists" in again.stderr and "Traceback" not in again.stderr


def test_replay_draws_the_recording_through_the_viewer(recorded, tmp_path):
    """`gyroviz replay` logs the loaded run with gyroviz.viewer: the .rrd holds the plate pose."""
    from rerun.chunk import RrdReader

    path, run = recorded
    rrd = tmp_path / "replay.rrd"
    out = subprocess.run([sys.executable, "-m", "gyroviz", "replay", str(path), "--save", str(rrd), "--no-response"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert f"{len(run):,} samples" in out.stdout and "complete" in out.stdout
    entities = {str(c.entity_path) for c in RrdReader(rrd).store().stream().to_chunks()}
    assert "/world/substrate/gimbal/plate" in entities and "/plots/phi/phi" in entities


@pytest.mark.parametrize("sig, code, says", [(signal.SIGINT, 130, "Ctrl-C"), (signal.SIGTERM, 143, "SIGTERM")])
def test_a_run_stopped_by_a_signal_is_closed_as_interrupted(tmp_path, sig, code, says):
    """Ctrl-C and SIGTERM (kill, timeout) unwind the command: the .part is a valid recording,
    marked interrupted, holding every sample that was handed over."""
    import time

    proc = subprocess.Popen([sys.executable, "-m", "gyroviz", "simulate", "--record", "--name", "stopped",
                             "--out", str(tmp_path), "--tau-end", "4e6"],
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    part = tmp_path / "stopped.mcap.part"
    deadline = time.monotonic() + 60
    while not (part.exists() and part.stat().st_size > 5e6) and time.monotonic() < deadline:
        time.sleep(0.05)  # until some chunks are written
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "interrupted" in err or "terminated" in err
    got = load(part)
    assert got.state == "interrupted" and says in got.status["message"]
    assert len(got.run) == int(got.status["samples"]) > 0
