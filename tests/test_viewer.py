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
from gyroviz.viewer.blueprint import blueprint_for  # noqa: E402
from gyroviz.viewer.decimate import minmax_indices  # noqa: E402
from gyroviz.viewer.log import nice_factor  # noqa: E402
from gyroviz.viewer.sink import add_viewer_args, has_display  # noqa: E402

UNITS = {"rad": 1.0, "mrad": 1e3, "µrad": 1e6, "nrad": 1e9}  # independent of the code under test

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


def _samples(batches):
    _, order, table = _column(batches, "sample")
    return table.column("sample").to_numpy()[order]


def _views(path):
    """The time-series and 2D views of the saved blueprint: {name: {"range", "legend", "query"}}."""
    reader = RrdReader(path)
    store = reader.store(store=reader.blueprints()[-1])
    views: dict = {}
    for ch in store.stream():
        parts = ch.entity_path.strip("/").split("/")
        if parts[0] != "view":
            continue
        row = ch.to_record_batch().to_pylist()[-1]
        v = views.setdefault(parts[1], {})
        for key, value in row.items():
            if ":" in key:
                name = key.split(":", 1)[1]
                v[name] = value[0] if isinstance(value, list) and len(value) == 1 and name != "query" else value
    return {v["display_name"]: v for v in views.values() if "display_name" in v}


def _view(views, folder):
    """The one view whose contents are `folder`/**."""
    (v,) = [v for v in views.values() if any(f"{folder}/**" in q for q in (v.get("query") or []))]
    return v


def _widest_label(lo, hi):
    """Characters of the widest tick label of [lo, hi]: the multiples of the largest power of
    ten that has a non-zero multiple inside."""
    step = 10.0 ** math.floor(math.log10(max(abs(lo), abs(hi))))
    ticks = [k * step for k in range(math.ceil(lo / step), math.floor(hi / step) + 1)]
    return max(len(("−" if t < 0 else "") + str(round(abs(t)))) for t in ticks)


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
    rec.send_blueprint(blueprint_for(info, params, response_plot=True))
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
    for path in (E.GIMBAL, E.PLATE, f"{E.PHI}/phi", f"{E.THETA}/theta"):
        _, order, table = _column(data["/" + path]["temporal"], "sample")
        assert table.num_rows == n, path
        assert np.array_equal(table.column("sample").to_numpy()[order], np.arange(n))
        t_ns = table.column("t").cast("int64").to_numpy()[order]
        assert np.max(np.abs(t_ns - np.round(run.tau / run.params.omega1 * 1e9))) <= 1
    assert info.transform_stride == 1 and info.bucket == 1


def test_logged_angles_are_the_run_in_a_unit_that_reads(logged):
    """phi and theta are logged as the run's values times the factor of the unit named in the
    titles (the unit in which the range's end reads 1 ... 1000), never exaggerated."""
    run, info, data, path = logged
    angle = info.scales.angle
    factor = UNITS[angle.unit]
    peak = max(np.abs(run.phi).max(), np.abs(run.theta).max())
    assert 1 <= angle.range[1] < 1000 and peak * factor < angle.range[1]
    assert np.array_equal(_values(data["/" + E.PHI + "/phi"]["temporal"]), run.phi * factor)
    assert np.array_equal(_values(data["/" + E.THETA + "/theta"]["temporal"]), run.theta * factor)
    views = _views(path)
    assert f"({angle.unit})" in next(n for n in views if "φ drive" in n)


def test_energies_are_per_period_extremes_in_their_unit(logged):
    """The mode energies change within a drive period only by a ripple: each period-long bucket
    keeps its min and max, real samples, times 10^-k of the unit in the title."""
    run, info, data, _ = logged
    e = run.energy
    unit = info.scales.energy.unit
    k = int(unit.split(" ")[0].replace("10", "", 1).translate(str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")))
    for name, x in (("sense", e.kin_sense + e.pot_sense), ("drive", e.kin_drive + e.pot_drive)):
        batches = data["/" + E.ENERGY + "/" + name]["temporal"]
        idx = _samples(batches)
        assert np.allclose(_values(batches), x[idx] * 10.0 ** -k, rtol=1e-12, atol=0)
        periods = math.ceil(len(run) / run.samples_per_period)
        assert len(idx) <= 2 * periods + 6
        assert x.max() in x[idx] and x.min() in x[idx]


def test_phi_and_theta_share_one_labelled_range_legends_off(logged):
    """The saved blueprint: phi and theta on the same fixed y range, which holds the data and
    has a labelled power-of-ten tick at least every sixth of the panel; every legend is off
    (the titles name the colours), so none covers data."""
    run, info, _, path = logged
    views = _views(path)
    phi, theta = _view(views, E.PHI), _view(views, E.THETA)
    assert phi["range"] == theta["range"]
    lo, hi = phi["range"]
    factor = UNITS[info.scales.angle.unit]
    peak = factor * max(np.abs(run.phi).max(), np.abs(run.theta).max())
    assert lo == -hi and peak < hi < 10.5 * peak
    assert hi / 10 ** math.floor(math.log10(hi)) <= 3.1  # at most 6 steps of a power of ten over [-R, R]
    plots = [v for v in views.values() if v.get("class_identifier") == "TimeSeries"]
    assert len(plots) >= 6
    assert all(v["visible"] is False for v in plots), "every time-series legend is off"
    assert all(v.get("range") for v in plots), "every time series has a fixed y range"


def test_stacked_panels_have_equally_wide_tick_labels(logged):
    """One left margin: the widest tick label of the energy panel under phi and theta has as
    many characters as theirs ("100" and "-10"), so the time cursor is one vertical line."""
    _, _, _, path = logged
    views = _views(path)
    phi, energy = _view(views, E.PHI), _view(views, E.ENERGY)
    assert _widest_label(*energy["range"]) == _widest_label(*phi["range"])
    assert energy["range"][0] <= 0 < energy["range"][1]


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
    f = UNITS[logged[1].scales.angle.unit]
    assert np.allclose(values[:, 0], f * env.a1) and np.allclose(values[:, 1], -f * env.a1)
    # +a1 and -a1 share one name: one legend entry, one hover label
    names = data["/" + E.PHI + "/envelope"]["static"][0].column("SeriesLines:names").to_pylist()[0]
    assert len(names) == 2 and len(set(names)) == 1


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
    assert np.array_equal(_values(data["/" + E.PHI + "/phi"]["temporal"]), run.phi[idx] * UNITS[info.scales.angle.unit])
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
    from gyroviz.core.beat import run_beat

    b = run_beat(run)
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


def test_analytic_error_panel_is_the_per_period_distance(tmp_path):
    """--analytic logs max |phi_(30) - phi| and |theta_(31) - theta| over each drive period, in
    the unit of its panel, against eqs. (30)-(31) evaluated independently at every sample; one
    point per period (not a full-resolution curve hidden under the band)."""
    from gyroviz.core.analytic import analytic_solution
    from gyroviz.core.slowflow import slow_flow

    params = get_preset("paper").params
    run = simulate(params, 600.0, samples_per_period=16)
    env = slow_flow(params, tau=np.arange(0.0, 600.0, params.drive_period))
    rec = rr.RecordingStream("gyroviz-test", recording_id="a")
    rec.save(tmp_path / "a.rrd")
    info = log_run(run, env, analytic=True, recording=rec)
    rec.send_blueprint(build_blueprint(analytic=True, scales=info.scales))
    rec.flush()
    rec.disconnect()
    data = _read(tmp_path / "a.rrd")
    sol = analytic_solution(env, tau=run.tau)
    spp, m = run.samples_per_period, (len(run) - 1) // run.samples_per_period
    unit = info.scales.error.unit
    factor = UNITS.get(unit) or 10.0 ** -int(unit.split(" ")[0][2:].translate(str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")))
    for key, x, xa in (("phi", run.phi, sol.phi), ("theta", run.theta, sol.theta)):
        batches = data["/" + E.ERROR + "/" + key]["temporal"]
        expected = np.abs(xa - x)[: m * spp].reshape(m, spp).max(axis=1)
        assert np.array_equal(_samples(batches), np.arange(m) * spp + spp // 2)
        # the slow flow is integrated on a different grid there: agreement to 1e-6 of a 2e-7 error
        assert np.allclose(_values(batches), factor * expected, rtol=1e-6, atol=0)
    lo, hi = _view(_views(tmp_path / "a.rrd"), E.ERROR)["range"]
    assert lo <= 0 and factor * expected.max() < hi


@pytest.mark.parametrize("preset", ["paper", "paper-small-damping"])
def test_response_legend_names_every_drawn_thing_outside_the_curves(preset, tmp_path):
    """Every family drawn in the response view has a legend label and no label names a thing
    not drawn; the labels sit under the x axis (outside the plot box, off the curves); folds,
    Hopf points and the operating point have distinct colours, those of their labels."""
    from gyroviz.core.detuning import detuning_window
    from gyroviz.core.response import frequency_response
    from gyroviz.viewer.response import H, log_response

    params = get_preset(preset).params
    branches = frequency_response(params, np.linspace(*detuning_window(params, 5e-3), 61))
    path = tmp_path / "r.rrd"
    rec = rr.RecordingStream("gyroviz-test", recording_id="r")
    rec.save(path)
    env_t = [rr.TimeColumn(E.TIMELINE_T, duration=[0.0, 1.0])]
    log_response(rr, rec, "/response", branches, sigma_run=params.sigma,
                 colors={"gimbal": (66, 135, 245), "plate": (245, 166, 35)}, env_t=env_t,
                 env_a1=np.array([1e-3, 2e-3]), env_a2=np.array([1e-3, 2e-3]))
    rec.flush()
    rec.disconnect()
    data = _read(path)
    legend = data["/response/legend"]["static"][0].to_pylist()[0]
    labels = legend["Points2D:labels"]
    assert all(y > H for _, y in legend["Points2D:positions"])
    drawn = {p.removeprefix("/response/") for p in data if p.startswith("/response/")} - {"grid", "axes", "ticks",
                                                                                         "legend"}
    words = {"a1/stable": "a₁", "a2/stable": "a₂", "a1/unstable": "dotted", "a2/unstable": "dotted",
             "folds": "fold", "hopf": "Hopf", "operating": "now", "sigma": "σ"}
    assert drawn <= set(words), drawn
    assert {w for e, w in words.items() if e in drawn} == {w for w in words.values() if any(w in lab for lab in labels)}
    colours = dict(zip(labels, legend["Points2D:colors"]))  # packed RGBA
    marks = {e: next(c for lab, c in colours.items() if words[e] in lab) for e in ("folds", "hopf", "operating")
             if e in drawn}
    assert len(set(marks.values())) == len(marks)
    for entity, colour in marks.items():
        row = data[f"/response/{entity}"]["static"][0].to_pylist()[0]
        key = next(k for k in row if k.endswith(":colors"))
        assert set(row[key]) == {colour}, entity
    if preset == "paper-small-damping":
        assert {"folds", "hopf"} <= drawn  # the multi-valued response: jumps and Hopf points


def test_detuning_window_holds_the_resonance():
    """The response drawn over the window: its peak inside, and fallen well below it at both ends."""
    from gyroviz.core.detuning import detuning_window
    from gyroviz.core.response import frequency_response

    params = get_preset("paper").params
    lo, hi = detuning_window(params, 5e-3)
    assert lo < params.sigma < hi
    b = frequency_response(params, np.linspace(lo, hi, 161))
    a1 = np.asarray(b.a1)
    sig = np.asarray(b.sigma)
    peak = a1.max()
    assert lo < sig[np.argmax(a1)] < hi
    assert a1[sig <= sig.min() + 1e-12].max() < 0.5 * peak and a1[sig >= sig.max() - 1e-12].max() < 0.5 * peak


def test_styles_reach_every_series_envelope_and_energy_part(tmp_path):
    """`styles` (as compare gives each run its own) sets the colour and legend name of every
    plotted series: angles, rates, energies and their parts, residuals, analytic error and
    envelopes (whose name goes in brackets after ±a)."""
    from gyroviz.core.slowflow import slow_flow

    params = get_preset("paper").params
    run = simulate(params, 600.0, samples_per_period=16)
    env = slow_flow(params, tau=np.arange(0.0, 600.0, params.drive_period))
    paths = [*E.SERIES, *E.ERRORS, *E.ENVELOPES]
    styles = {p: ((10 + i, 200, 30), f"run X {i}") for i, p in enumerate(paths)}
    rec = rr.RecordingStream("gyroviz-test", recording_id="s")
    rec.save(tmp_path / "s.rrd")
    log_run(run, env, analytic=True, recording=rec, prefix="/runs/X", styles=styles)
    rec.flush()
    rec.disconnect()
    data = _read(tmp_path / "s.rrd")
    for path, ((r, g, b), name) in styles.items():
        (batch,) = data[f"/runs/X/{path}"]["static"]
        row = batch.to_pylist()[0]
        packed = (r << 24) | (g << 16) | (b << 8) | 255
        assert set(row["SeriesLines:colors"]) == {packed}, path
        expected = f"{E.ENVELOPES[path][0]} ({name})" if path in E.ENVELOPES else name
        assert set(row["SeriesLines:names"]) == {expected}, path


def test_show_runs_puts_runs_on_one_scale(tmp_path):
    """Two runs of different amplitude shown together are logged in one unit, with one range
    in the layout, each under its prefix (the overlay compares like with like)."""
    import types

    from gyroviz.viewer.show import Shown, show_runs

    params = get_preset("paper").params
    a = simulate(params, 600.0, samples_per_period=16)
    b = simulate(params.replace(f0=params.f0 * 40), 600.0, samples_per_period=16)
    rec = rr.RecordingStream("gyroviz-test", recording_id="m")
    rec.save(tmp_path / "m.rrd")
    sink = types.SimpleNamespace(rec=rec, send_blueprint=lambda bp: rec.send_blueprint(bp))
    infos, _ = show_runs(sink, [Shown("/runs/A", a), Shown("/runs/B", b)])
    rec.flush()
    rec.disconnect()
    assert infos["/runs/A"].scales == infos["/runs/B"].scales
    factor = UNITS[infos["/runs/A"].scales.angle.unit]
    data = _read(tmp_path / "m.rrd")
    for prefix, run in (("/runs/A", a), ("/runs/B", b)):
        assert np.array_equal(_values(data[f"{prefix}/{E.PHI}/phi"]["temporal"]), run.phi * factor)
    _, hi = _view(_views(tmp_path / "m.rrd"), E.PHI)["range"]
    assert hi > factor * np.abs(b.phi).max() > 10 * factor * np.abs(a.phi).max()


@pytest.mark.parametrize("peak", [3e-6, 4.7e-5, 2.4e-4, 1e-3, 2.9e-3, 5.5e-3, 9.9e-3, 0.031, 0.4])
def test_angle_ranges_have_labelled_ticks(peak):
    """For any peak, the range holds it with at most 10x to spare, and its power-of-ten ticks
    cut [-R, R] into 2 to 6 steps: at least -s, 0, s carry a number, each step is at least 1/6 of
    the panel (28 px of the 170 px panels at 1280x720: Rerun labels ticks 20 px apart)."""
    from gyroviz.viewer.plots import angle_scale

    s = angle_scale(peak)
    lo, hi = s.range
    assert s.factor in UNITS.values() and UNITS[s.unit] == s.factor
    assert lo == -hi and peak * s.factor * 1.05 <= hi <= 10.5 * peak * s.factor
    step = 10.0 ** math.floor(math.log10(hi))
    assert 2 <= math.floor(2 * hi / step + 1e-9) <= 6


@pytest.mark.parametrize("glyphs", [2, 3, 4])
@pytest.mark.parametrize("peak", [1.3e-9, 7.7e-6, 1.2e-5, 0.5, 42.0])
def test_positive_ranges_match_the_label_width(peak, glyphs):
    """An energy-type range [0, R] holds the peak, shows 1 to 5.6 ticks of 10^(g-1), and its
    widest label has the asked number of characters."""
    from gyroviz.viewer.plots import positive_scale

    s = positive_scale(peak, glyphs, "u")
    lo, hi = s.range
    assert lo <= 0 < peak * s.factor * 1.05 <= hi
    assert 1 <= hi / 10 ** (glyphs - 1) < 5.6 * 1.031
    assert _widest_label(lo, hi) == glyphs


@pytest.mark.slow
@pytest.mark.parametrize("size", [(1280, 720), (1600, 900)])
def test_time_cursor_is_one_vertical_line_in_a_snapshot(tmp_path, size):
    """In the real viewer, the time cursor of phi, theta and the energy panel under them sits
    in the same pixel column: the stacked panels share one left margin."""
    import imageio.v3 as iio

    from gyroviz.core.slowflow import slow_flow
    from gyroviz.viewer.show import show_run
    from gyroviz.viewer.snapshot import snapshot, vulkan_available

    ok, where = vulkan_available()
    if not ok:
        pytest.skip(f"no Vulkan driver in {where}")
    params = get_preset("beating").params
    run = simulate(params, 30000.0, samples_per_period=16)
    env = slow_flow(params, tau=np.arange(0.0, 30000.0, params.drive_period))
    rec = rr.RecordingStream("gyroviz-test", recording_id="c")
    rec.save(tmp_path / "c.rrd")
    show_run(argparse.Namespace(rec=rec, send_blueprint=lambda bp: rec.send_blueprint(bp)), run, env)
    rec.flush()
    rec.disconnect()
    png = snapshot(tmp_path / "c.rrd", tmp_path / "c.png", time_s=0.6 * run.t[-1], size=size)
    im = iio.imread(png)[..., :3].astype(int)
    w, h = im.shape[1], im.shape[0]
    grey = (np.ptp(im, axis=2) < 10) & (im[..., 0] > 150)  # the light grey cursor
    x0, x1 = int(0.45 * w), int(0.74 * w)  # the plot column of the default layout (5:4:3)
    columns = []
    for top, bottom in ((0.1, 0.32), (0.41, 0.63), (0.71, 0.93)):  # inside phi, theta, energy
        counts = grey[int(top * h):int(bottom * h), x0:x1].sum(axis=0)
        counts[: int(0.05 * w)] = 0  # the y axis line at the panel's left edge
        columns.append(tuple(x0 + np.flatnonzero(counts >= 0.8 * counts.max())))  # the cursor is 2 px wide
    assert columns[0] == columns[1] == columns[2], columns
