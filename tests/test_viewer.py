"""The Rerun viewer: what log_run writes, read back from the .rrd with rerun.chunk.RrdReader."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from gyroviz.core.kinematics import orientations  # noqa: E402
from gyroviz.core.simulate import simulate  # noqa: E402
from gyroviz.errors import ParameterError, RecordingError  # noqa: E402
from gyroviz.presets import get_preset  # noqa: E402
from gyroviz.viewer import build_blueprint, log_run, open_sink  # noqa: E402
from gyroviz.viewer import entities as E  # noqa: E402
from gyroviz.viewer.decimate import minmax_indices  # noqa: E402
from gyroviz.viewer.log import nice_factor  # noqa: E402
from gyroviz.viewer.sink import add_viewer_args, has_display  # noqa: E402
from gyroviz.viewer.summary import beat, peak_envelope  # noqa: E402

K = 7.0  # an exaggeration that is not the automatic one, so a missing factor shows


def _read(path):
    """{entity: {"static": [record batches], "temporal": [record batches]}}."""
    out: dict = {}
    for ch in RrdReader(path).store().stream():
        kind = "static" if ch.is_static else "temporal"
        out.setdefault(ch.entity_path, {"static": [], "temporal": []})[kind].append(ch.to_record_batch())
    return out


def _column(batches, name):
    """One column over all temporal chunks of an entity, sorted by the sample timeline."""
    import pyarrow as pa

    # the strobe timeline's poses are chunks of their own, without the sample timeline
    tables = pa.concat_tables([pa.Table.from_batches([b]) for b in batches if "sample" in b.schema.names])
    order = np.argsort(tables.column("sample").to_numpy(), kind="stable")
    col = tables.column(name).combine_chunks()
    return col, order, tables


def _values(batches, name="Scalars:scalars"):
    col, order, _ = _column(batches, name)
    return np.asarray(col.flatten().to_numpy(zero_copy_only=False))[order]


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    from gyroviz.core.response import frequency_response
    from gyroviz.core.slowflow import slow_flow

    params = get_preset("paper").params
    run = simulate(params, 1500.0, samples_per_period=16)
    env = slow_flow(params, tau=np.arange(0.0, 1500.0, params.drive_period))
    branches = frequency_response(params, np.linspace(-3e-4, 3e-4, 41))
    path = tmp_path_factory.mktemp("viewer") / "run.rrd"
    rec = rr.RecordingStream("gyroviz-test", recording_id="t")
    rec.save(path)
    info = log_run(run, env, branches, exaggerate=K, exaggerate_turn=3.0, recording=rec, name="test")
    rec.send_blueprint(build_blueprint(exaggerate=info.exaggerate, exaggerate_turn=info.exaggerate_turn))
    rec.flush()
    rec.disconnect()
    return run, info, _read(path), path


def test_entity_tree(logged):
    _, _, data, _ = logged
    expected = [E.WORLD, *E.BODIES.values(), *E.MESHES.values(), *E.SERIES, *E.ENVELOPES, E.SUMMARY,
                f"{E.RESPONSE}/a1/stable", f"{E.RESPONSE}/a2/stable", f"{E.RESPONSE}/operating"]
    missing = [p for p in expected if "/" + p not in data]
    assert not missing
    for body in E.BODIES.values():  # each body: a transform per sample (the axes are named lines)
        assert data["/" + body]["temporal"]
    for mesh in E.MESHES.values():
        assert data["/" + mesh]["static"] and not data["/" + mesh]["temporal"]


def test_sample_counts_and_timelines(logged):
    run, info, data, _ = logged
    n = len(run)
    for path in (E.GIMBAL, E.PLATE, f"{E.PHI}/phi", f"{E.THETA}/theta", f"{E.ENERGY}/drive"):
        _, order, table = _column(data["/" + path]["temporal"], "sample")
        assert table.num_rows == n, path
        assert np.array_equal(table.column("sample").to_numpy()[order], np.arange(n))
        t_ns = table.column("t").cast("int64").to_numpy()[order]
        assert np.max(np.abs(t_ns - np.round(run.tau / run.params.omega1 * 1e9))) <= 1
    assert info.transform_stride == 1 and info.bucket == 1


def test_logged_angles_equal_the_run(logged):
    run, _, data, _ = logged
    assert np.array_equal(_values(data["/" + E.PHI + "/phi"]["temporal"]), run.phi)
    assert np.array_equal(_values(data["/" + E.THETA + "/theta"]["temporal"]), run.theta)
    e = run.energy
    assert np.array_equal(_values(data["/" + E.ENERGY + "/sense"]["temporal"]), e.kin_sense + e.pot_sense)


def test_quaternions_equal_the_kinematics(logged):
    run, _, data, _ = logged
    o = orientations(3.0 * run.params.omega_z * run.tau, K * run.phi, K * run.theta)
    for path, expected in ((E.GIMBAL, o.gimbal_local), (E.PLATE, o.plate_local)):
        col, order, _ = _column(data["/" + path]["temporal"], "Transform3D:quaternion")
        q = np.asarray(col.flatten().flatten().to_numpy(zero_copy_only=False), float).reshape(-1, 4)[order]
        assert np.max(np.abs(q - expected)) < 1e-6  # float32 storage
    # the substrate turns about z by the (exaggerated) Omega_z t at the samples it was logged
    col, order, table = _column(data["/" + E.SUBSTRATE]["temporal"], "Transform3D:quaternion")
    q = np.asarray(col.flatten().flatten().to_numpy(zero_copy_only=False), float).reshape(-1, 4)[order]
    idx = table.column("sample").to_numpy()[order]
    assert np.max(np.abs(q - o.substrate_quat[idx])) < 1e-6


def test_envelope_is_the_slow_flow(logged):
    run, _, data, _ = logged
    from gyroviz.core.slowflow import slow_flow

    col, order, _ = _column(data["/" + E.PHI + "/envelope"]["temporal"], "Scalars:scalars")
    values = np.array(col.to_pylist(), float)[order]
    env = slow_flow(run.params, tau=np.arange(0.0, 1500.0, run.params.drive_period))
    assert np.allclose(values[:, 0], env.a1) and np.allclose(values[:, 1], -env.a1)


def test_blueprint_and_summary_are_saved(logged):
    _, _, data, path = logged
    assert RrdReader(path).blueprints(), "the default blueprint is in the file"
    text = data["/" + E.SUMMARY]["static"][0].column("TextDocument:text").to_pylist()[0][0]
    assert "×7" in text and "2π/ω_z" in text and "ω_z" in text


def test_minmax_decimation_keeps_every_extreme():
    rng = np.random.default_rng(1)
    x = np.sin(np.arange(100_003) * 0.37) * (1 + rng.random(100_003))
    idx = minmax_indices(x, 10_000)
    assert len(idx) <= 10_000 and np.all(np.diff(idx) > 0)
    assert idx[0] == 0 and idx[-1] == len(x) - 1
    k = math.ceil(2 * len(x) / (10_000 - 4))
    kept = set(idx.tolist())
    for b in range(0, len(x) - k, k * 97):  # spot-check buckets against an independent argmin/argmax
        block = x[b:b + k]
        assert b + int(np.argmax(block)) in kept and b + int(np.argmin(block)) in kept
    assert np.array_equal(minmax_indices(x[:500], 1000), np.arange(500))


def test_long_run_decimation_logs_real_samples(tmp_path):
    run = simulate(get_preset("paper").params, 3000.0)
    rec = rr.RecordingStream("gyroviz-test", recording_id="d")
    rec.save(tmp_path / "d.rrd")
    info = log_run(run, exaggerate=1, recording=rec, max_points=2000, max_transforms=5000)
    rec.flush()
    rec.disconnect()
    data = _read(tmp_path / "d.rrd")
    _, order, table = _column(data["/" + E.PHI + "/phi"]["temporal"], "sample")
    idx = table.column("sample").to_numpy()[order]
    assert len(idx) <= 2000 and info.bucket > 1
    assert np.array_equal(_values(data["/" + E.PHI + "/phi"]["temporal"]), run.phi[idx])
    assert run.phi.max() in run.phi[idx] and run.phi.min() in run.phi[idx]
    _, _, poses = _column(data["/" + E.GIMBAL]["temporal"], "sample")
    assert poses.num_rows == math.ceil(len(run) / info.transform_stride) <= 5000


def test_exaggeration_factor():
    assert [nice_factor(v) for v in (0.5, 1, 1.9, 2, 4.99, 7, 63.6, 240)] == [1, 1, 1, 2, 2, 5, 50, 200]
    run = simulate(get_preset("paper").params, 800.0)
    with pytest.raises(ParameterError):
        log_run(run, exaggerate=0, recording=rr.RecordingStream("x"))
    with pytest.raises(ParameterError, match="styles for plots/phi/ph are not allowed"):
        log_run(run, recording=rr.RecordingStream("x"), styles={"plots/phi/ph": ((1, 2, 3), "typo")})


def test_beat_period_matches_the_normal_modes():
    """Free decay of the linear gyroscope (alpha = 0): the drive envelope beats at 2 pi / omega_z,
    the difference of the normal-mode frequencies sqrt(1 + omega_z^2/4) +- omega_z/2 (closed
    form). With alpha = 1 the amplitude-dependent shift shortens the early beats by ~2 %."""
    params = get_preset("beating").params.replace(alpha1=0.0, alpha2=0.0)
    run = simulate(params, 2.3 * 2 * math.pi / params.omega_z, samples_per_period=8)
    b = beat(*peak_envelope(run), params)
    assert b.predicted_tau == pytest.approx(2 * math.pi / params.omega_z)
    assert b.measured_tau == pytest.approx(b.predicted_tau, rel=2e-3)
    assert b.exchanges >= 2


def test_viewer_flags_cover_rerun_script_add_args():
    ours, theirs = argparse.ArgumentParser(), argparse.ArgumentParser()
    add_viewer_args(ours)
    rr.script_add_args(theirs)
    flags = {s for a in theirs._actions for s in a.option_strings} - {"-h", "--help"}
    mine = {s for a in ours._actions for s in a.option_strings}
    assert flags <= mine
    args = ours.parse_args(["--connect", "rerun+http://127.0.0.1:1/proxy"])
    assert args.connect == "rerun+http://127.0.0.1:1/proxy"
    assert ours.parse_args(["--connect"]).connect is True


def test_has_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    assert not has_display()
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert has_display()


def test_sink_saves_part_then_renames_and_never_overwrites(tmp_path):
    args = argparse.Namespace(save=str(tmp_path / "x.rrd"))
    lines = []
    sink = open_sink(args, "x", say=lines.append)
    assert sink.mode == "save" and (tmp_path / "x.rrd.part").exists() and not (tmp_path / "x.rrd").exists()
    rr.log("a", rr.Scalars(1.0), recording=sink.rec)
    sink.finish()
    assert (tmp_path / "x.rrd").exists() and not (tmp_path / "x.rrd.part").exists()
    assert any("rerun " in ln for ln in lines)
    with pytest.raises(RecordingError):
        open_sink(args, "x")
    headless = open_sink(argparse.Namespace(headless=True), "auto", recordings_dir=tmp_path / "rec", say=lines.append)
    headless.abort()
    assert not any((tmp_path / "rec").iterdir()), "an aborted .rrd leaves nothing behind"


def test_connect_to_nothing_fails_at_once():
    import socket
    import time

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(RecordingError, match="no viewer listens"):
        open_sink(argparse.Namespace(connect=str(port)), "c")
    assert time.monotonic() - t0 < 10


def test_residuals_are_the_per_period_maximum_on_a_log_scale(logged):
    """Each logged point is log10 max |Delta| over one whole drive period, from the substitution
    of (30)-(31) into (9)-(10); it lies orders of magnitude below the forcing f0 it balances."""
    from gyroviz.core.analytic import analytic_solution
    from gyroviz.core.slowflow import slow_flow

    run, _, data, _ = logged
    spp = run.samples_per_period
    env = slow_flow(run.params, tau=np.arange(0.0, 1500.0, run.params.drive_period))
    d1, d2 = analytic_solution(env, tau=run.tau).residuals()
    m = (len(run) - 1) // spp
    for path, d in ((f"{E.RESIDUAL}/delta1", d1), (f"{E.RESIDUAL}/delta2", d2)):
        batches = data["/" + path]["temporal"]
        _, order, table = _column(batches, "sample")
        idx = table.column("sample").to_numpy()[order]
        expected = np.abs(d[: m * spp]).reshape(m, spp).max(axis=1)
        assert np.array_equal(idx, np.arange(m)[expected > 0] * spp + spp // 2)
        assert np.allclose(_values(batches), np.log10(expected[expected > 0]), atol=1e-9)
    assert 10 ** _values(batches).max() < 1e-3 * run.params.f0


def test_analytic_overlay_is_logged_at_full_resolution(tmp_path):
    from gyroviz.core.slowflow import slow_flow

    params = get_preset("paper").params
    run = simulate(params, 600.0, samples_per_period=16)
    env = slow_flow(params, tau=np.arange(0.0, 600.0, params.drive_period))
    rec = rr.RecordingStream("gyroviz-test", recording_id="a")
    rec.save(tmp_path / "a.rrd")
    info = log_run(run, env, analytic=True, recording=rec)
    rec.flush()
    rec.disconnect()
    data = _read(tmp_path / "a.rrd")
    for path in E.ANALYTIC:
        assert info.points[path] == len(run)
    phi_a = _values(data["/" + E.PHI + "/analytic"]["temporal"])
    assert np.max(np.abs(phi_a - run.phi)) < 0.05 * np.max(np.abs(run.phi))  # eq. (30) follows the motion
