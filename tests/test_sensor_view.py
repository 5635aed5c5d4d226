"""The sensor view from a recording: `gyroviz sensor --record`, then `replay` / `view` (which
rebuilds the .rrd from the MCAP) and `compare`, read back from the real .rrd with
`rerun.chunk.RrdReader`: the sensor entities hold the true rate of the profile, the recorded
demodulated reading, and the substrate turned by psi(t)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gyroviz.cli import main
from gyroviz.core.rate import RateProfile
from gyroviz.recording import load

RATE = "step:w1=100,rise=0.02,t0=0.02"


def _record(capsys, out, name, *extra):
    assert main(["sensor", "--rate", RATE, "--duration", "0.12", "--record", "--name", name, "--out", str(out),
                 "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)["recording"]


def _chunks(rrd):
    from rerun.chunk import RrdReader

    by_path: dict[str, list] = {}
    for chunk in RrdReader(rrd).store().stream().to_chunks():
        by_path.setdefault(str(chunk.entity_path), []).append(chunk)
    return by_path


def _scalars(chunks):
    """(sample index, t, values) of the temporal Scalars rows of one entity."""
    for chunk in chunks:
        rb = chunk.to_record_batch()
        if "Scalars:scalars" in rb.schema.names and "sample" in rb.schema.names:
            values = np.array([v[0] for v in rb.column("Scalars:scalars").to_pylist()])
            return np.array(rb.column("sample").to_pylist()), values
    raise AssertionError("no scalars")


def _theta_panel(rrd):
    """(the θ panel's title in the saved blueprint, the series names logged under sensor/theta,
    one list an entity)."""
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    titles = {}
    for chunk in reader.store(store=reader.blueprints()[-1]).stream():
        row = chunk.to_record_batch().to_pylist()[-1]
        if row.get("ViewBlueprint:space_origin"):
            titles[row["ViewBlueprint:space_origin"][0]] = row["ViewBlueprint:display_name"][0]
    names = [rb.column("SeriesLines:names").to_pylist()[-1]
             for chunks in (v for k, v in _chunks(rrd).items() if k.startswith("/sensor/theta/"))
             for rb in (c.to_record_batch() for c in chunks) if "SeriesLines:names" in rb.schema.names]
    return titles["sensor/theta"], names


def _names_what_is_drawn(title, names):
    """The title has one part per entity drawn (then the unit), each part naming its series."""
    parts = title.rsplit(" (", 1)[0].split(" · ")
    assert len(parts) == len(names), (title, names)
    assert all(any(n in part for part in parts) for entity in names for n in entity), (title, names)


def _dps(w, omega1):
    return np.asarray(w) * omega1 * 180 / math.pi


def test_view_rebuilds_the_sensor_view_from_the_recording(capsys, tmp_path):
    from gyroviz.cli.rebuild import rrd_for

    path = _record(capsys, tmp_path, "step")
    rrd = rrd_for(path, say=lambda _: None)
    assert rrd.name == "step.rrd"
    chunks = _chunks(rrd)
    for entity in ("/sensor/rate/true", "/sensor/rate/demodulated", "/sensor/error/error",
                   "/sensor/quadrature/quadrature", "/sensor/theta/carrier", "/sensor/theta/envelope",
                   "/sensor/theta/slowflow", "/sensor/profile"):
        assert entity in chunks, entity
    title, names = _theta_panel(rrd)
    _names_what_is_drawn(title, names)
    assert "slow flow violet" in title
    rec = load(path)
    p = rec.params
    # the true rate is the profile given on the command line, evaluated independently here
    profile = RateProfile.physical("step", p.omega1, w1=100, rise=0.02, t0=0.02)
    idx, true = _scalars(chunks["/sensor/rate/true"])
    np.testing.assert_allclose(true, _dps(profile(rec.run.tau[idx]), p.omega1), rtol=1e-12, atol=1e-9)
    assert true.max() == pytest.approx(100.0)
    # the demodulated rate is the recorded reading at the same samples
    idx_d, measured = _scalars(chunks["/sensor/rate/demodulated"])
    reading, _ = rec.sensor.reading(p.omega1)
    by_index = dict(zip(rec.sensor.index.tolist(), reading))
    np.testing.assert_array_equal(measured, [by_index[i] for i in idx_d])
    _, err = _scalars(chunks["/sensor/error/error"])
    np.testing.assert_allclose(err, measured - true, atol=1e-9)
    # theta in the angle unit in which its peak reads 1 ... 1000: the run's theta times a power of ten
    idx_t, theta = _scalars(chunks["/sensor/theta/carrier"])
    i = int(np.argmax(np.abs(theta)))
    factor = theta[i] / rec.run.theta[idx_t[i]]
    assert factor == pytest.approx(10.0 ** round(math.log10(factor)), rel=1e-12) and factor >= 1e3
    assert 1 <= np.abs(theta).max() < 1000
    np.testing.assert_allclose(theta, rec.run.theta[idx_t] * factor, rtol=1e-12)
    # the substrate turns by psi(t) times one factor: the ramp of a step, not omega_z t (0 here)
    sub = next(c for c in chunks["/world/substrate"] if "sample" in c.to_record_batch().schema.names
           and c.to_record_batch().num_rows > 100).to_record_batch()
    samples = np.array(sub.column("sample").to_pylist())
    q = np.array([v[0] for v in sub.column("Transform3D:quaternion").to_pylist()])
    yaw = 2 * np.arctan2(q[:, 2], q[:, 3])
    psi = rec.rate_columns.psi[samples]
    turned = psi > 1e-3 * psi.max()
    factor = yaw[turned] / psi[turned]
    np.testing.assert_allclose(factor, factor[0], rtol=1e-6)
    assert factor[0] >= 1 and psi.max() > 0


def test_compare_of_sensor_runs_overlays_their_channels(capsys, tmp_path):
    a = _record(capsys, tmp_path, "a")
    b = _record(capsys, tmp_path, "b", "--set", "c2=3e-4")
    rrd = tmp_path / "cmp.rrd"
    assert main(["compare", a, b, "--save", str(rrd)]) == 0
    capsys.readouterr()
    chunks = _chunks(rrd)
    for label in ("A", "B"):
        for name in ("true", "rate", "error", "quadrature"):
            assert f"/vs/sensor/{label}/{name}" in chunks
    rec_b = load(b)
    idx, rate_b = _scalars(chunks["/vs/sensor/B/rate"])
    reading, _ = rec_b.sensor.reading(rec_b.params.omega1)
    by_index = dict(zip(rec_b.sensor.index.tolist(), reading))
    np.testing.assert_array_equal(rate_b, [by_index[i] for i in idx])
    # a wider sense line responds faster: B's reading leads A's in the rise
    _, rate_a = _scalars(chunks["/vs/sensor/A/rate"])
    assert rate_b[len(rate_b) // 2] > rate_a[len(rate_a) // 2]
    # on the strobe timeline (Play's) the substrate turns by psi at the very instants the run's
    # own poses (at Omega_z t = 0 here) were logged, so psi's poses replace them
    import pyarrow as pa

    strobe = {}
    for c in chunks["/runs/B/world/substrate"]:
        rb = c.to_record_batch()
        if "strobe" in rb.schema.names and "sample" not in rb.schema.names and rb.num_rows > 1:
            q = np.array([v[0] for v in rb.column("Transform3D:quaternion").to_pylist()])
            yaw = 2 * np.arctan2(q[:, 2], q[:, 3])
            ns = rb.column("strobe").cast(pa.int64()).to_numpy()  # to_pylist would round to microseconds
            strobe["psi" if np.any(yaw != 0) else "zero"] = (ns, yaw)
    assert set(strobe) == {"psi", "zero"}
    np.testing.assert_array_equal(strobe["psi"][0], strobe["zero"][0])
    t_s = strobe["psi"][0] / 1e9
    psi = rec_b.rate.psi(t_s * rec_b.params.omega1)
    factor = strobe["psi"][1][psi > 1e-3 * psi.max()] / psi[psi > 1e-3 * psi.max()]
    np.testing.assert_allclose(factor, factor[0], rtol=1e-5)


def test_name_without_record_is_one_line(capsys):
    assert main(["sensor", "--rate", RATE, "--name", "x"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--name 'x' is not allowed without --record" in err[0], err


def test_replay_of_a_sensor_recording_takes_the_3d_factors_and_refuses_analytic(capsys, tmp_path):
    """`replay --exaggerate K` draws the sensor view's device at K (the scene label says so);
    --analytic, which the sensor view has no panel for, is one line and writes nothing."""
    path = _record(capsys, tmp_path, "k")
    rrd = tmp_path / "k7.rrd"
    assert main(["replay", path, "--exaggerate", "7", "--exaggerate-turn", "3", "--save", str(rrd)]) == 0
    capsys.readouterr()
    label = _chunks(rrd)["/world/label"][0].to_record_batch()
    text = str(label.column("Points3D:labels").to_pylist())
    assert "×7" in text and "ψ(t) ×3" in text
    bad = tmp_path / "bad.rrd"
    assert main(["replay", path, "--analytic", "--save", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--analytic is not allowed for a recording under a rate profile" in err[0]
    assert not bad.exists()


def test_sensor_view_without_a_slow_flow(tmp_path):
    """A recording without its slow flow (recovered, or run with the amplitude loop) still
    gets the sensor view: theta and its demodulated envelope, no slow-flow series, and the θ
    panel's title names only what is drawn."""
    from gyroviz.core import sensor
    from gyroviz.core.demod import demodulate
    from gyroviz.core.simulate import simulate
    from gyroviz.presets import get_preset
    from gyroviz.viewer.sensor_view import save_sensor_view

    p = get_preset("sensor").params
    profile = RateProfile.physical("step", p.omega1, w1=100, rise=0.02, t0=0.02)
    run = simulate(p, 0.08 * p.omega1, rate=profile, progress=False)
    cal = sensor.calibrate(p)
    trace = sensor.sensor_trace(demodulate(run.tau, run.phi, run.theta, p.p, chi=cal.chi), cal, 32)
    save_sensor_view(str(tmp_path / "s.rrd"), run, trace, unit="deg/s", slow_flow_a2=None)
    chunks = _chunks(tmp_path / "s.rrd")
    assert "/sensor/theta/carrier" in chunks and "/sensor/theta/envelope" in chunks
    assert "/sensor/theta/slowflow" not in chunks
    title, names = _theta_panel(tmp_path / "s.rrd")
    _names_what_is_drawn(title, names)
    assert "slow flow" not in title


def test_replay_draws_the_sensor_device_at_the_factor_sensor_picks(capsys, tmp_path):
    """Without --exaggerate, replay draws the device at the factor `gyroviz sensor --rrd` picks
    for the same run (not at the true scale: the sensor recording keeps no factor)."""
    path = _record(capsys, tmp_path, "f")
    replayed, direct = tmp_path / "r.rrd", tmp_path / "d.rrd"
    assert main(["replay", path, "--save", str(replayed)]) == 0
    assert main(["sensor", "--rate", RATE, "--duration", "0.12", "--rrd", str(direct)]) == 0
    capsys.readouterr()

    def label(rrd):
        return _chunks(rrd)["/world/label"][0].to_record_batch().column("Points3D:labels").to_pylist()[0][0]

    assert label(replayed) == label(direct) and "×1 " not in label(replayed).split("·")[0]
