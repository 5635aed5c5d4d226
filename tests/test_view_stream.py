"""The streamed view of a run (`gyroviz.viewer.stream`): what it keeps and logs block by block
is what the whole run gives, read back from the .rrd files with rerun.chunk.RrdReader."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader

from gyroviz.core.simulate import simulate
from gyroviz.core.slowflow import slow_flow
from gyroviz.core.streamed_steady import SteadyStream
from gyroviz.presets import get_preset
from gyroviz.viewer import entities as E
from gyroviz.viewer.decimate import minmax_indices
from gyroviz.viewer.log import log_run
from gyroviz.viewer.stream import MinMaxStream, PeakStream, ViewStream


@pytest.mark.parametrize("n, budget", [(1000, 5000), (1000, 1000), (10_007, 500), (4096, 64), (5000, 7)])
def test_a_series_fed_in_blocks_keeps_the_whole_series_min_max(n, budget):
    rng = np.random.default_rng(n + budget)
    x = np.round(rng.normal(size=n), 1)  # rounded: ties and flat stretches, where argmin takes the first
    x[n // 3: n // 3 + 200] = 0.5
    t = np.arange(n) * 0.1
    want = minmax_indices(x, budget)
    for _ in range(3):
        cuts = np.sort(rng.choice(np.arange(1, n), size=rng.integers(1, 12), replace=False))
        s = MinMaxStream(n, budget)
        for a, b in zip([0, *cuts], [*cuts, n]):
            s.feed(t[a:b], x[a:b])
        idx, ts, xs = s.finish()
        np.testing.assert_array_equal(idx, want)
        np.testing.assert_array_equal(ts, t[want])
        np.testing.assert_array_equal(xs, x[want])


def test_per_period_peaks_fed_in_blocks_are_those_of_the_whole_run():
    from gyroviz.core.beat import peak_envelope

    p = get_preset("paper").params
    run = simulate(p, 300 * p.drive_period + 0.4, progress=False)  # a partial period at the end
    want = peak_envelope(run)
    rng = np.random.default_rng(5)
    s = PeakStream(len(run), run.samples_per_period, p.drive_period / run.samples_per_period)
    cuts = np.sort(rng.choice(np.arange(1, len(run)), size=9, replace=False))
    for a, b in zip([0, *cuts], [*cuts, len(run)]):
        s.feed(run.phi[a:b], run.theta[a:b])
    for got, ref in zip(s.finish(), want):
        np.testing.assert_array_equal(got, ref)
    assert len(want[0]) == 300


@pytest.mark.parametrize("periods, budget", [(10.0, 100), (1000.37, 100), (5000.0, 7), (0.3, 5)])
def test_the_thinned_strobe_instants_are_every_jth_of_all(periods, budget):
    from gyroviz.core.strobe import strobe_instants, thinned_instants
    from gyroviz.viewer.decimate import stride

    T, advance = 2.0 * np.pi / 1.0001, 1 / 1500.0
    for tau_end in (periods * T, float(strobe_instants(0.0, periods * T, T, advance)[0][-1])):
        every = strobe_instants(0.0, tau_end, T, advance)[0]
        np.testing.assert_array_equal(thinned_instants(tau_end, T, advance, budget),
                                      every[::stride(len(every), budget)])


def _read(path) -> dict:
    """{entity: [record batches of its temporal chunks]}."""
    out: dict = {}
    for ch in RrdReader(path).store().stream():
        if not ch.is_static:
            out.setdefault(ch.entity_path, []).append(ch.to_record_batch())
    return out


def _table(batches, timeline: str):
    """The rows of the chunks on `timeline`, in its order: (times, {column: values})."""
    import pyarrow as pa

    table = pa.concat_tables([pa.Table.from_batches([b]) for b in batches if timeline in b.schema.names])
    order = np.argsort(table.column(timeline).to_numpy(), kind="stable")
    cols = {}
    for name in table.column_names:
        if ":" in name:
            col = table.column(name).combine_chunks()
            while pa.types.is_list(col.type) or pa.types.is_fixed_size_list(col.type):
                col = col.flatten()
            cols[name] = np.asarray(col.to_numpy(zero_copy_only=False)).reshape(len(table), -1)[order]
    return table.column(timeline).to_numpy()[order], cols


def test_a_streamed_view_logs_what_log_run_logs_of_the_whole_run(tmp_path):
    """Small budgets, so that the series are bucketed, the poses strided and the strobe poses
    thinned, and blocks of 8,192 samples that cut buckets, strides and drive periods."""
    p = get_preset("paper").params
    tau_end = 4000 * p.drive_period
    envelope = slow_flow(p, tau=np.arange(0.0, tau_end, p.drive_period))
    k, kt, points, transforms = 40.0, 1.0, 3000, 5000

    whole = simulate(p, tau_end, progress=False, energy=True)
    a = rr.RecordingStream("gyroviz-test")
    a.save(tmp_path / "whole.rrd")
    log_run(whole, envelope, None, exaggerate=k, exaggerate_turn=kt, recording=a, max_points=points,
            max_transforms=transforms)
    a.flush()
    a.disconnect()

    b = rr.RecordingStream("gyroviz-test")
    b.save(tmp_path / "streamed.rrd")
    view = ViewStream(rr, b, p, "cubic", len(whole), whole.samples_per_period, k=k, kt=kt, max_points=points,
                      max_transforms=transforms)
    steady = SteadyStream(p.p, whole.samples_per_period, then=view)
    streamed = simulate(p, tau_end, progress=False, callback=steady, keep=False)
    counts = view.finish(streamed, envelope, steady.end_state(p.drive_period))
    b.flush()
    b.disconnect()

    A, B = _read(tmp_path / "whole.rrd"), _read(tmp_path / "streamed.rrd")
    series = [f"{E.PHI}/phi", f"{E.THETA}/theta", f"{E.RATES}/dphi", f"{E.RATES}/dtheta", f"{E.ENERGY}/drive",
              f"{E.ENERGY}/sense", f"{E.ENERGY_PARTS}/kin_drive", f"{E.ENERGY_PARTS}/pot_sense"]
    for path in series + list(E.ENVELOPES):
        entity = E.join("/", path)
        ta, ca = _table(A[entity], "sample")
        tb, cb = _table(B[entity], "sample")
        np.testing.assert_array_equal(tb, ta, err_msg=path)
        np.testing.assert_array_equal(cb["Scalars:scalars"], ca["Scalars:scalars"], err_msg=path)
    assert counts[f"{E.PHI}/phi"] < points  # bucketed
    for body in E.BODIES.values():
        entity = E.join("/", body)
        for timeline in ("sample", "strobe"):
            ta, ca = _table(A[entity], timeline)
            tb, cb = _table(B[entity], timeline)
            np.testing.assert_array_equal(tb, ta, err_msg=f"{body} on {timeline}")
            np.testing.assert_array_equal(cb["Transform3D:quaternion"], ca["Transform3D:quaternion"])
    # the summary: end state, beat, factors, decimation and parameters the same (the solver's
    # wall time and the notes differ)
    summaries = []
    for path in ("whole.rrd", "streamed.rrd"):
        (ch,) = [c for c in RrdReader(tmp_path / path).store().stream() if c.entity_path == E.join("/", E.SUMMARY)]
        text = ch.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
        summaries.append(text.split("**Solver**")[0])
    assert summaries[0] == summaries[1]
    assert "a₁ = " in summaries[0] and "Beat" in summaries[0]
    n_poses = len(_table(B[E.join("/", E.BODIES["gimbal"])], "sample")[0])
    assert 0 < n_poses <= transforms and n_poses < len(whole)  # strided
    # and what the streamed view is not: the same poses at another factor
    _, cb = _table(B[E.join("/", E.BODIES["gimbal"])], "sample")
    assert np.abs(cb["Transform3D:quaternion"][:, 0]).max() > 10 * np.abs(np.sin(0.5 * whole.phi)).max()


def test_rows_sent_in_chunks_read_back_whole_and_in_order(tmp_path):
    """`send_rows` cuts 40 values, and `send_poses` 40 poses on t/sample and 40 on strobe,
    into chunks of at most 7 rows, the last one short; the file holds every row once, with
    its times and values."""
    from gyroviz.core.kinematics import axis_quat
    from gyroviz.viewer.chunks import send_rows
    from gyroviz.viewer.motion import send_poses

    n, rows = 40, 7
    sample = np.arange(0, 3 * n, 3)
    t, angle = 1e-4 * sample, np.linspace(-0.5, 0.5, n)
    rec = rr.RecordingStream("gyroviz-test")
    rec.save(tmp_path / "rows.rrd")
    send_rows(rr, "/y", n, lambda sl: ([rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=sample[sl])],
                                       rr.Scalars.columns(scalars=angle[sl])), rec, rows=rows)
    send_poses(rr, rec, "/q", angle, 1, t=t, sample=sample, rows=rows)
    send_poses(rr, rec, "/q", -angle, 0, strobe=2e-4 * sample, rows=rows)
    rec.flush()
    rec.disconnect()
    chunks = _read(tmp_path / "rows.rrd")
    assert sorted(b.num_rows for b in chunks["/y"]) == [5] + [rows] * 5
    assert sorted(b.num_rows for b in chunks["/q"]) == [5, 5] + [rows] * 10
    times, cols = _table(chunks["/y"], "sample")
    np.testing.assert_array_equal(times, sample)
    np.testing.assert_array_equal(cols["Scalars:scalars"][:, 0], angle)
    for timeline, times_of, q in (("sample", sample, axis_quat(angle, 1)), ("t", t, axis_quat(angle, 1)),
                                  ("strobe", 2e-4 * sample, axis_quat(-angle, 0))):
        times, cols = _table(chunks["/q"], timeline)
        if timeline == "sample":
            np.testing.assert_array_equal(times, sample)
        else:  # nanoseconds
            np.testing.assert_allclose(times.astype(np.int64), times_of * 1e9, rtol=0, atol=1.0)
        np.testing.assert_array_equal(cols["Transform3D:quaternion"], q.astype(np.float32), err_msg=timeline)


def test_simulate_save_streams_a_whole_rrd_and_never_overwrites(tmp_path):
    env = {"PYTHONPATH": str(__import__("pathlib").Path(__file__).resolve().parent.parent)}
    import os

    env = {**os.environ, **env}
    env.pop("DISPLAY", None)
    cmd = [sys.executable, "-m", "gyroviz", "simulate", "--tau-end", "2000", "--save", str(tmp_path / "x.rrd"),
           "--record", "--out", str(tmp_path)]
    both = subprocess.run([*cmd, "--connect"], env=env, capture_output=True, text=True, timeout=300)
    assert both.returncode != 0 and "--save and --connect" in both.stderr and "Traceback" not in both.stderr
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert not list(tmp_path.glob("*.part"))
    entities = _read(tmp_path / "x.rrd")
    assert E.join("/", f"{E.PHI}/phi") in entities and E.join("/", E.BODIES["plate"]) in entities
    assert RrdReader(tmp_path / "x.rrd").blueprints(), "the layout is in the file"
    size = (tmp_path / "x.rrd").stat().st_size
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode != 0
    lines = [line for line in again.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "x.rrd" in lines[0] and "Traceback" not in again.stderr, again.stderr
    assert (tmp_path / "x.rrd").stat().st_size == size
    assert len(list(tmp_path.glob("*.mcap"))) == 1  # the refused run recorded nothing
