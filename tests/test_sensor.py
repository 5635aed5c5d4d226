"""The sensor: demodulation, slow flow with a rate profile, scale factor, step response, bandwidth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyroviz.core import sensor
from gyroviz.core.demod import baseband, demodulate
from gyroviz.core.params import Params
from gyroviz.core.rate import RateProfile
from gyroviz.core.simulate import simulate
from gyroviz.core.slowflow import slow_flow
from gyroviz.errors import ParameterError

# damping ten times the paper's, so that the full model settles in short runs
FAST = Params(c1=4e-4, c2=4e-4, f0=4.4e-6, omega_z=0.0)


def test_whole_period_averaging_leaks_while_the_envelope_changes_and_the_butterworth_does_not():
    p = 1.0
    tau = np.arange(0, 40000, 2 * math.pi / p / 32)
    a = 1e-3 * 0.5 * (1 + np.tanh((tau - 20000) / 2000))
    x = a * np.cos(p * tau - 0.3)
    inner = (tau > 5000) & (tau < 35000)
    exact = a * np.exp(-0.3j)
    err_box = np.abs(baseband(tau, x, p, method="boxcar") - exact)[inner].max()
    err_bw = np.abs(baseband(tau, x, p) - exact)[inner].max()
    slope = np.abs(np.gradient(a, tau))[inner].max()
    # the trailing whole-period average lags by half a period (plus a ripple at 2p)
    assert err_box == pytest.approx(slope * math.pi, rel=0.35)
    assert err_bw < 1e-3 * err_box


def test_a_smooth_steps_envelope_from_the_full_model_follows_the_slow_flow_with_the_same_profile():
    rate = RateProfile.step(0.0, 2e-4, rise=2e3, tau0=1e4)
    run = simulate(FAST, 3e4, progress=False, rate=rate)
    env = run.envelope()
    sf = slow_flow(FAST, tau=env.tau, rate=rate)
    const = slow_flow(FAST.replace(omega_z=2e-4), tau=env.tau)
    scale = env.a2.max()
    assert np.abs(env.a2 - sf.a2).max() < 1e-3 * scale
    assert np.abs(env.a1 - sf.a1).max() < 1e-3 * env.a1.max()
    assert np.abs(env.a2 - const.a2).max() > 0.3 * scale  # the profile matters
    # the demodulated rate channel of the run against the slow flow's output
    cal = sensor.calibrate(FAST)
    dem = demodulate(run.tau, run.phi, run.theta, FAST.p, chi=cal.chi)
    x = slow_flow(FAST, tau=run.tau, rate=rate).state
    y = sensor.output(x, cal.chi).real
    inner = (run.tau > 2000) & (run.tau < 2.8e4)
    assert np.abs(dem.rate - y)[inner].max() < 2e-3 * np.abs(y).max()


# a general rigid body (every j nonzero), the sense mistuned by 0.4 line widths and the drive detuned
GENERAL = FAST.replace(j1=0.3, j2=-0.8, j3=0.8, j4=0.4, w=1.0001, sigma=5e-5)


@pytest.mark.parametrize("params", [FAST, GENERAL], ids=["paper-j", "general-j"])
def test_the_quasi_static_scale_factor_of_the_full_model_is_the_slow_flows(params):
    sf = sensor.scale_factor(params, 4e-4, n=5, rate_min=0.0)
    cal = sf.calibration
    for wz in (1e-4, 4e-4):
        run = simulate(params.replace(omega_z=wz), 6e4, progress=False)
        dem = demodulate(run.tau, run.phi, run.theta, params.p, chi=cal.chi)
        tail = run.tau > 5e4
        y_full = dem.rate[tail].mean()
        y_sf = np.interp(wz, sf.omega_z, sf.output)
        assert y_full == pytest.approx(y_sf, rel=2e-3)
        assert abs(dem.quadrature[tail].mean()) < 0.2 * abs(y_full)


def test_the_open_loop_linear_scale_factor_is_the_closed_form_and_amplitude_control_straightens_it():
    lin = FAST.replace(alpha1=0.0, alpha2=0.0)
    sf = sensor.scale_factor(lin, 1.2e-3, n=13, rate_min=0.0)
    p = lin
    closed = p.f0 * abs(p.j3) * sf.omega_z / (p.c1 * p.c2 - p.j2 * p.j3 * sf.omega_z**2)
    np.testing.assert_allclose(sf.output, closed, rtol=1e-8, atol=1e-12)
    assert sf.full_scale[1] == pytest.approx(math.sqrt(p.c1 * p.c2), rel=0.25)  # where it peaks
    assert sf.calibration.scale_factor == pytest.approx(p.f0 * abs(p.j3) / (p.c1 * p.c2), rel=1e-6)
    agc = sensor.scale_factor(lin, 1.2e-3, n=13, rate_min=0.0, agc=True)
    assert agc.nonlinearity < 1e-8
    assert agc.full_scale[1] == agc.omega_z[-1]
    np.testing.assert_allclose(agc.a1[1:], agc.a1[0], rtol=1e-10)


@pytest.mark.parametrize("params", [FAST, GENERAL], ids=["paper-j", "general-j"])
def test_the_small_signal_bandwidth_of_the_full_model_is_the_linearised_slow_flows(params):
    cal = sensor.calibrate(params)
    bw = sensor.bandwidth(params)
    nu = bw.nu_3db
    H = sensor.transfer(params, [nu], cal=cal)[0]
    assert abs(H) == pytest.approx(1 / math.sqrt(2), rel=1e-6)
    amp = 1e-5
    periods = 5
    run = simulate(params, periods * 2 * math.pi / nu + 3e4, progress=False,
                   rate=RateProfile.sine(amp, nu, tau0=3e4))
    dem = demodulate(run.tau, run.phi, run.theta, params.p, chi=cal.chi)
    last = run.tau > run.tau[-1] - 2 * 2 * math.pi / nu
    s = run.tau[last] - 3e4
    basis = np.column_stack([np.sin(nu * s), np.cos(nu * s), np.ones_like(s)])
    c = np.linalg.lstsq(basis, dem.rate[last], rcond=None)[0]
    measured = complex(c[0], c[1]) / (cal.scale_factor * amp)
    assert abs(measured) == pytest.approx(abs(H), rel=0.02)
    assert math.degrees(np.angle(measured)) == pytest.approx(math.degrees(np.angle(H)), abs=2.0)


def test_the_step_response_rings_at_the_beat_when_the_modes_are_matched():
    # light damping, linear: the slow flow's eigenvalues are -c/2 +- i omega_z/2
    p = Params(c1=2e-5, c2=2e-5, f0=1e-8, alpha1=0.0, alpha2=0.0, omega_z=0.0)
    st = sensor.step_response(p, 4e-5, rise=500.0, duration=6e5)
    assert st.beat == pytest.approx(2e-5, rel=1e-6)
    assert st.ringing == pytest.approx(st.beat, rel=0.01)
    assert st.overshoot > 0.5
    closed = p.f0 * 4e-5 / (p.c1 * p.c2 + 16e-10)
    assert st.final == pytest.approx(closed, rel=1e-6)


def test_bad_inputs_get_one_line():
    with pytest.raises(ParameterError, match="rate_max=-1 is not allowed"):
        sensor.scale_factor(FAST, -1)
    with pytest.raises(ParameterError, match="method='mean' is not allowed"):
        baseband(np.arange(10.0), np.zeros(10), 1.0, method="mean")


def test_an_amplitude_loop_settles_on_the_ideal_amplitude_control_steady_state():
    p = Params()  # the paper's case: open loop, the drive is drained at omega_z ~ c
    wz = 6.64e-5
    st = sensor.step_response(p, wz, agc_time=2e4, duration=3e6, samples=4001)
    ideal = sensor.scale_factor(p, wz, n=5, rate_min=0.0, agc=True)
    open_loop = sensor.scale_factor(p, wz, n=5, rate_min=0.0)
    assert st.output[-1] == pytest.approx(ideal.output[-1], rel=1e-4)
    assert st.f0[-1] == pytest.approx(ideal.f0[-1], rel=1e-4)
    assert abs(ideal.output[-1] - open_loop.output[-1]) > 0.1 * ideal.output[-1]
