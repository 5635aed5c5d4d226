"""The sensor commands: units, JSON, one-line errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gyroviz.cli import main


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_scale_factor_reads_small_rates_back_in_deg_per_s(capsys):
    out = _json(capsys, ["scale-factor", "--range", "20", "--points", "5", "--json"])
    rate, reading = np.array(out["rate"]), np.array(out["reading"])
    np.testing.assert_allclose(reading, rate, rtol=2e-3, atol=1e-9)
    assert out["full_scale"] == [-20.0, 20.0]
    rad = _json(capsys, ["scale-factor", "--range", "20", "--points", "5", "--json", "--unit", "rad/s"])
    assert rad["scale_factor_rad_per_unit"] == pytest.approx(out["scale_factor_rad_per_unit"] * 180 / math.pi)


def test_bandwidth_of_the_sensor_preset_is_its_line_width(capsys):
    out = _json(capsys, ["bandwidth", "--json"])
    from gyroviz import preset

    p = preset("sensor")
    assert out["f_3db_hz"] == pytest.approx(p.c2 / 2 * p.omega1 / (2 * math.pi), rel=1e-2)


def test_sensor_reads_a_slow_ramp_and_writes_a_figure(capsys, tmp_path):
    fig = tmp_path / "s.png"
    out = _json(capsys, ["sensor", "--rate", "ramp:w1=50,duration=3", "--duration", "3", "--json",
                         "--figure", str(fig)])
    assert fig.stat().st_size > 10_000
    s = out["samples"]
    # a ramp much slower than the sensor's time constant (0.23 s): the reading lags the true rate by about it
    lag = (np.array(s["true"][-3:]) - np.array(s["rate"][-3:])) / (50 / 3)
    assert np.all((lag > 0.1) & (lag < 0.4))


@pytest.mark.parametrize("argv, match", [
    (["sensor", "--rate", "step:w1=100,rise=-1"], "rise time -"),
    (["sensor", "--rate", "square:w0=1"], "kind='square' is not allowed"),
    (["sensor", "--rate", "sine:amplitude=nan,freq=1"], "amplitude=nan is not allowed"),
    (["sensor", "--rate", "step:w1"], "KEY=VALUE pairs"),
    (["sensor", "--set", "f0=0.05", "--rate", "step:w1=100,rise=0.001", "--duration", "0.01"], "past the escape"),
    (["scale-factor", "--range", "-3"], "--range -3.0 is not allowed"),
    (["sensor", "--rate", "step:w1=100,rise=0.01", "--agc-time", "-1"], "--agc-time -1.0 is not allowed"),
])
def test_bad_input_is_one_line(capsys, argv, match):
    assert main(argv) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0], err


def test_a_table_with_decreasing_times_is_refused(capsys, tmp_path):
    f = tmp_path / "r.csv"
    f.write_text("t,rate\n0,0\n0.2,10\n0.1,20\n")
    assert main(["sensor", "--rate-table", str(f)]) == 2
    assert "t 0.1 in row 3 does not follow 0.2" in capsys.readouterr().err


def test_the_sensor_view_recording_carries_the_true_rate_and_the_substrate_turn(tmp_path, capsys):
    pytest.importorskip("rerun")
    import pyarrow as pa
    from rerun.chunk import RrdReader

    from gyroviz import preset
    from gyroviz.core.rate import RateProfile

    rrd = tmp_path / "s.rrd"
    assert main(["sensor", "--rate", "ramp:w1=90,duration=0.5", "--duration", "0.6", "--rrd", str(rrd)]) == 0
    capsys.readouterr()
    found: dict = {}
    for ch in RrdReader(rrd).store().stream():
        if not ch.is_static:
            found.setdefault(ch.entity_path, []).append(pa.Table.from_batches([ch.to_record_batch()]))

    def series(entity, column):
        t = pa.concat_tables([x for x in found[entity] if "sample" in x.schema.names])
        values = t.column(column).combine_chunks().flatten()
        while pa.types.is_list(values.type) or pa.types.is_fixed_size_list(values.type):
            values = values.flatten()
        values = np.asarray(values.to_numpy(zero_copy_only=False)).reshape(len(t), -1)
        sample = t.column("sample").to_numpy()
        # a sample logged twice: the later row is the one the viewer shows
        last = len(sample) - 1 - np.unique(sample[::-1], return_index=True)[1]
        return sample[last], values[last]

    p = preset("sensor")
    dtau = p.drive_period / 32
    sample, true = series("/sensor/rate/true", "Scalars:scalars")
    ramp = RateProfile.physical("ramp", p.omega1, w1=90, duration=0.5)
    np.testing.assert_allclose(true[:, 0], ramp(sample * dtau) * p.omega1 * 180 / math.pi, rtol=1e-9, atol=1e-9)
    sample, quat = series("/world/substrate", "Transform3D:quaternion")
    yaw = 2 * np.arctan2(quat[:, 2], quat[:, 3])
    psi = ramp.psi(np.arange(sample.max() + 1) * dtau)[sample]
    # drawn exaggerated by a 1-2-5 factor (a turn of 0.55 rad: x2 to reach a quarter turn)
    k = float(np.median(np.unwrap(yaw)[psi > 0.01] / psi[psi > 0.01]))
    assert k == pytest.approx(2.0, rel=1e-6)
    np.testing.assert_allclose(np.unwrap(yaw), k * psi, atol=1e-6)


def test_amplitude_loop_from_the_command_line_raises_the_drive_and_records_no_open_loop_flow(tmp_path, capsys):
    """`--agc-time`: a rate drains the open-loop drive, so the loop raises f0; the recording keeps
    the loop's time constant and no slow flow (the slow flow would hold f0 fixed)."""
    from gyroviz.recording import load

    assert main(["sensor", "--rate", "step:w1=300,rise=0.01,t0=0.01", "--agc-time", "0.02", "--duration", "0.1",
                 "--record", "--name", "agc", "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["agc_time_s"] == 0.02 and out["f0_end"] > out["f0_start"] * (1 + 1e-3)
    rec = load(out["recording"])
    assert rec.config["config"]["agc_time_s"] == 0.02 and rec.envelope is None and rec.sensor is not None


@pytest.mark.parametrize("command", ["sensor", "scale-factor", "bandwidth"])
def test_a_figure_file_matplotlib_cannot_write_is_refused_before_the_run(capsys, tmp_path, command):
    argv = [command, "--figure", str(tmp_path / "f.xyz")] + (["--rate", "step:w1=10"] if command == "sensor" else [])
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "f.xyz' is not allowed: the file name must end in one of .png" in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())
