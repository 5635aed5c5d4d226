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
    assert np.all((0.1 < lag) & (lag < 0.4))


@pytest.mark.parametrize("argv, match", [
    (["sensor", "--rate", "step:w1=100,rise=-1"], "rise time -"),
    (["sensor", "--rate", "square:w0=1"], "kind='square' is not allowed"),
    (["sensor", "--rate", "sine:amplitude=nan,freq=1"], "amplitude=nan is not allowed"),
    (["sensor", "--rate", "step:w1"], "KEY=VALUE pairs"),
    (["sensor", "--set", "f0=0.05", "--rate", "step:w1=100,rise=0.001", "--duration", "0.01"], "past the escape"),
    (["scale-factor", "--range", "-3"], "--range -3.0 is not allowed"),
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
