"""Recordings of runs under a rate profile: the profile in the metadata, omega_z, its derivative
and psi beside every sample (written as the run streams), the demodulated output, the /tf
substrate turned by psi; read back by the mcap library's own reader and by `load`; recordings
without them still load."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from gyroviz.core import sensor
from gyroviz.core.demod import demodulate
from gyroviz.core.rate import RateProfile
from gyroviz.core.simulate import simulate
from gyroviz.errors import ParameterError
from gyroviz.presets import get_preset
from gyroviz.recording import Recorder, channels, load, recover

TAU_END = 4.0e4  # 20k samples: three sample blocks, several views


def bits(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)


def _profile(params) -> RateProfile:
    return RateProfile.sine(20 * math.pi / 180 / params.omega1, 2 * math.pi * 30 / params.omega1,
                            w0=5 * math.pi / 180 / params.omega1, tau0=500.0)


def _record(out, name, *, keep=True, sensor_trace=True, max_frames=channels.MAX_FRAMES):
    params = get_preset("sensor").params
    profile = _profile(params)
    solver = {"tau_end": TAU_END, "samples_per_period": 32, "rtol": 1e-10, "atol": 1e-14}
    cal = sensor.calibrate(params)
    with Recorder(out, name, params=params, preset="sensor", solver=solver, rate=profile,
                  max_frames=max_frames) as rec:
        run = simulate(params, TAU_END, rate=profile, callback=rec.on_samples, keep=keep)
        trace = None
        if keep and sensor_trace:
            dem = demodulate(run.tau, run.phi, run.theta, params.p, chi=cal.chi)
            trace = sensor.sensor_trace(dem, cal, 32, max_points=1000)
        rec.finish(run, None, sensor=trace)
    return rec.path, run, trace, profile


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    return _record(tmp_path_factory.mktemp("sensor-rec"), "sine")


def _mcap_messages(path, topic):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        return [(ch, msg, dec) for _, ch, msg, dec in reader.iter_decoded_messages(topics=[topic])]


def test_rate_channel_through_the_mcap_library(recorded):
    """omega_z, its derivative and psi at every sample, as the mcap reader and protobuf decode them,
    equal the profile evaluated on the run's grid and its integral, bit for bit."""
    path, run, _, profile = recorded
    msgs = _mcap_messages(path, channels.TOPIC_RATE)
    assert [m[2].start for m in msgs] == list(range(0, len(run), channels.BLOCK))
    w = np.concatenate([np.array(m[2].omega_z) for m in msgs])
    dw = np.concatenate([np.array(m[2].domega_z) for m in msgs])
    psi = np.concatenate([np.array(m[2].psi) for m in msgs])
    want_w, want_dw = profile.evaluate(run.tau)
    assert np.array_equal(bits(w), bits(want_w)) and np.array_equal(bits(dw), bits(want_dw))
    assert np.array_equal(bits(psi), bits(profile.psi(run.tau)))
    # psi against the closed-form integral of the sine: the recorded yaw is the substrate's
    a, nu, w0, tau0 = (profile.values[k] for k in ("amplitude", "nu", "w0", "tau0"))
    s = np.clip(run.tau - tau0, 0, None)
    exact = w0 * run.tau + a / nu * (1 - np.cos(nu * s))
    np.testing.assert_allclose(psi, exact, rtol=0, atol=1e-9 * np.abs(exact).max())
    # the profile's definition sits in the channel's metadata too, for other tools
    assert json.loads(msgs[0][0].metadata["profile"]) == profile.to_dict()


def test_load_rebuilds_the_profile_and_the_columns(recorded):
    path, run, _trace, profile = recorded
    r = load(path)
    assert r.rate is not None and r.run.rate is not None
    assert np.array_equal(r.rate.packed, profile.packed) and r.rate.kind == "sine"
    assert np.array_equal(bits(r.rate_columns.psi), bits(profile.psi(run.tau)))
    # the Run from the file turns its substrate by psi (Run.orientations), not by omega_z tau
    np.testing.assert_array_equal(r.run.orientations().substrate_quat, run.orientations().substrate_quat)


def test_sensor_channel_and_its_reading(recorded):
    path, run, trace, _ = recorded
    msgs = _mcap_messages(path, channels.TOPIC_SENSOR)
    meta = msgs[0][0].metadata
    assert float(meta["scale_factor"]) == trace.scale_factor and float(meta["chi"]) == trace.chi
    rate = np.concatenate([np.array(m[2].rate) for m in msgs])
    dps = np.concatenate([np.array(m[2].rate_dps) for m in msgs])
    assert np.array_equal(bits(rate), bits(trace.rate))
    p = run.params
    np.testing.assert_allclose(dps, trace.rate / trace.scale_factor * p.omega1 * 180 / math.pi, rtol=1e-15)
    back = load(path).sensor
    for k in ("index", "tau", "rate", "quadrature", "envelope"):
        assert np.array_equal(getattr(back, k), getattr(trace, k)), k
    assert back.scale_factor == trace.scale_factor and back.chi == trace.chi and back.stride == trace.stride
    reading, _quad = back.reading(p.omega1, "rad/s")
    np.testing.assert_allclose(reading * 180 / math.pi, dps, rtol=1e-14)


def test_tf_substrate_turns_by_psi(recorded):
    """The /tf substrate frame is the yaw psi(t) (true scale here), not omega_z t."""
    path, run, _, profile = recorded
    msgs = _mcap_messages(path, channels.TOPIC_TF)
    idx = np.array([m[1].sequence for m in msgs])
    z = np.array([m[2].transforms[0].rotation.z for m in msgs])
    wq = np.array([m[2].transforms[0].rotation.w for m in msgs])
    yaw = 2 * np.arctan2(z, wq)
    psi = profile.psi(run.tau)[idx]
    np.testing.assert_allclose(yaw, psi, atol=1e-12)
    assert np.ptp(psi) > 1e-4  # the sine turns it measurably


def test_streamed_run_records_the_same_columns(tmp_path, recorded):
    """keep=False: the recorder gets the samples block by block from a window; the rate columns
    and views carry on across blocks exactly as in the kept run."""
    path_a, run, _, _ = recorded
    path_b, streamed, _, _ = _record(tmp_path, "streamed", keep=False)
    a, b = load(path_a), load(path_b)
    assert len(streamed) == len(run)
    assert np.array_equal(bits(a.rate_columns.psi), bits(b.rate_columns.psi))
    assert np.array_equal(bits(a.run.theta), bits(b.run.theta))
    tf_a = [m[1].data for m in _mcap_messages(path_a, channels.TOPIC_TF)]
    tf_b = [m[1].data for m in _mcap_messages(path_b, channels.TOPIC_TF)]
    assert tf_a == tf_b
    assert b.sensor is None  # nothing demodulated: no sensor channel


def test_recover_rebuilds_the_rate_channel(tmp_path):
    params = get_preset("sensor").params
    profile = _profile(params)
    solver = {"tau_end": TAU_END, "samples_per_period": 32, "rtol": 1e-10, "atol": 1e-14}
    with Recorder(tmp_path, "cut", params=params, preset="sensor", solver=solver, rate=profile) as rec:
        run = simulate(params, TAU_END, rate=profile, callback=rec.on_samples)
        rec.abort("failed", "stopped by the test")
    out = recover(rec.part_path)
    r = load(out)
    assert not r.complete and r.rate is not None
    n = len(r.run)
    assert n == len(run)
    assert np.array_equal(bits(r.rate_columns.psi), bits(profile.psi(run.tau[:n])))


def test_a_constant_rate_recording_has_no_rate_channel(tmp_path):
    """A run without a profile is recorded as before (four promised channels) and loads with
    rate None; a sensor output without a profile is refused."""
    params = get_preset("sensor").params
    solver = {"tau_end": 2000.0, "samples_per_period": 32, "rtol": 1e-10, "atol": 1e-14}
    with Recorder(tmp_path, "plain", params=params, solver=solver) as rec:
        run = simulate(params, 2000.0, callback=rec.on_samples)
        rec.finish(run)
    r = load(rec.path)
    assert r.rate is None and r.rate_columns is None and r.sensor is None and r.run.rate is None
    assert len(channels.parse_promise(r.metadata["channels"])) == len(channels.LAYOUT)
    with Recorder(tmp_path, "bad", params=params, solver=solver) as rec:
        run = simulate(params, 2000.0, callback=rec.on_samples)
        dem = demodulate(run.tau, run.phi, run.theta, params.p)
        with pytest.raises(ParameterError, match="sensor= is not allowed for a run recorded without rate="):
            rec.finish(run, sensor=sensor.sensor_trace(dem, None, 32))
    assert not rec.path.exists()
    with pytest.raises(ParameterError, match="rate='step' is not allowed"):
        Recorder(tmp_path, "bad2", params=params, solver=solver, rate="step")


def test_list_names_the_profile_instead_of_a_constant_rate(tmp_path, capsys):
    """`gyroviz list` shows a profile run's kind where a constant-rate run shows omega_z."""
    from gyroviz.cli import main
    from gyroviz.recording import list_recordings

    path, *_ = _record(tmp_path, "sine")
    params = get_preset("sensor").params
    solver = {"tau_end": 2000.0, "samples_per_period": 32, "rtol": 1e-10, "atol": 1e-14}
    with Recorder(tmp_path, "plain", params=params, solver=solver) as rec:
        rec.finish(simulate(params, 2000.0, callback=rec.on_samples))
    infos = {i.name: i for i in list_recordings(tmp_path)}
    assert infos["sine"].rate == load(path).rate.kind == "sine" and infos["plain"].rate == ""
    assert infos["sine"].to_dict()["rate"] == "sine"
    assert main(["list", str(tmp_path)]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if ".mcap" in line}
    assert "sine profile" in rows["sine.mcap"] and "profile" not in rows["plain.mcap"]
    assert f"{params.omega_z:g}" in rows["plain.mcap"].split()


def test_export_carries_the_rate_columns(recorded, tmp_path):
    """A profile run's export has omega_z, its derivative and psi beside the samples: the
    profile evaluated here, independently of the recording."""
    from gyroviz.cli import main

    path, run, _, profile = recorded
    src = tmp_path / "s.mcap"
    src.write_bytes(path.read_bytes())
    assert main(["export", str(src), "--format", "npz"]) == 0
    z = np.load(tmp_path / "s.npz")
    np.testing.assert_array_equal(bits(z["phi"]), bits(run.phi))
    w, dw = profile.evaluate(run.tau)
    np.testing.assert_allclose(z["omega_z"], w, rtol=0, atol=1e-15 * np.max(np.abs(w)))
    np.testing.assert_allclose(z["domega_z"], dw, rtol=0, atol=1e-15 * np.max(np.abs(dw)))
    np.testing.assert_allclose(z["psi"], profile.psi(run.tau), rtol=1e-12)


def test_views_behind_the_samples_are_written_on_closing_with_the_yaw_psi(tmp_path, monkeypatch):
    """A views write that fails with something other than the disk (the samples before it are
    already in the file) leaves the views behind the samples; closing the failed recording
    writes them, the /tf substrate still turned by psi rather than omega_z t."""
    params = get_preset("sensor").params
    profile = _profile(params)
    write_views = channels.write_views
    failed = []

    def fail_once(*args, **kw):
        if not failed:
            failed.append(args[4:6])  # the (start, stop) samples it was given
            raise RuntimeError("views write refused once")
        return write_views(*args, **kw)

    monkeypatch.setattr(channels, "write_views", fail_once)
    solver = {"tau_end": TAU_END, "samples_per_period": 32, "rtol": 1e-10, "atol": 1e-14}
    rec = Recorder(tmp_path, "behind", params=params, preset="sensor", rate=profile, solver=solver)
    with pytest.raises(RuntimeError, match="views write refused once"), rec:
        rec.finish(simulate(params, TAU_END, rate=profile, samples_per_period=32, rtol=1e-10, atol=1e-14,
                            callback=rec.on_samples))
    assert rec.status == "failed" and failed == [(0, channels.CHUNK_SAMPLES)]
    msgs = _mcap_messages(rec.part_path, channels.TOPIC_TF)
    idx = np.array([m[1].sequence for m in msgs])
    assert idx.min() == 0 and idx.max() >= channels.CHUNK_SAMPLES // 2  # the views of the first chunk
    z = np.array([m[2].transforms[0].rotation.z for m in msgs])
    wq = np.array([m[2].transforms[0].rotation.w for m in msgs])
    tau = load(rec.part_path).run.tau
    psi = profile.psi(tau)[idx]
    np.testing.assert_allclose(2 * np.arctan2(z, wq), psi, atol=1e-12)
    assert np.ptp(psi - params.omega_z * tau[idx]) > 1e-4  # omega_z t would be told apart
