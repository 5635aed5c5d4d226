"""The amplitude loop in the full model (`gyroviz.core.agc`): against the slow flow with the
same integrating loop, against the ideal loop's steady state, and the integration in pieces
against `simulate`'s."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyroviz.core import sensor
from gyroviz.core.agc import at_rest_steady, simulate_agc
from gyroviz.core.rate import RateProfile
from gyroviz.core.simulate import simulate
from gyroviz.errors import ParameterError
from gyroviz.presets import get_preset


@pytest.fixture(scope="module")
def params():
    return at_rest_steady(get_preset("sensor").params)


def test_the_full_models_loop_follows_the_slow_flows_controlled_envelope(params):
    """A step to 300 deg/s from the settled state: the full model's torque and measured drive
    amplitude follow the slow flow with the same loop f0' = f0 (a1_ref - a1) / (a1_ref T), and
    the torque ends on the ideal loop's steady state (Newton, f0 unknown, a1 = a1_ref)."""
    profile = RateProfile.physical("step", params.omega1, w1=300, rise=0.02, t0=0.02)
    T = 5e3
    c = simulate_agc(params, 1.5e5, agc_time=T, rate=profile)
    x0 = sensor.rest_state(params)
    tau = np.concatenate([[0.0], c.tau_update])
    x, f0 = sensor.agc_flow(params, profile, x0, tau, T)
    a1 = 2 * np.hypot(x[1:, 0], x[1:, 1])
    assert c.a1_ref == pytest.approx(2 * math.hypot(x0[0], x0[1]), rel=1e-12)
    change = c.f0[-1] / params.f0 - 1
    assert change > 0.01  # the loop works: the Coriolis drain takes > 1 % of the drive
    np.testing.assert_allclose(c.f0, f0[1:], rtol=0.02 * change)
    np.testing.assert_allclose(c.a1, a1, rtol=0, atol=2e-4 * c.a1_ref)
    ideal = sensor.steady_point(params, profile.values["w1"], x[-1], agc_a1=c.a1_ref, f0=float(f0[-1]))
    assert c.f0[-1] == pytest.approx(ideal.f0, rel=0.02 * change)
    # without the loop the drive amplitude falls: the loop is what holds it
    open_loop = simulate(params, 1.5e5, rate=profile)
    periods = c.run.samples_per_period
    end = slice(-periods, None)
    a1_open = abs(np.dot(open_loop.phi[end], np.exp(-1j * params.p * open_loop.tau[end]))) * 2 / periods
    assert (c.a1_ref - a1_open) / c.a1_ref > 10 * abs(c.a1[-1] - c.a1_ref) / c.a1_ref


def test_pieces_without_an_update_are_simulates_run_bit_for_bit(params):
    """Integrated piece by piece, as the loop does, but with no update inside the run: the
    same numbers as one `simulate`."""
    profile = RateProfile.physical("sine", params.omega1, amplitude=50, freq=20)
    n_periods = 200
    c = simulate_agc(params, n_periods * params.drive_period, agc_time=1e4, rate=profile, every=n_periods + 1)
    run = simulate(params, n_periods * params.drive_period, rate=profile)
    assert len(c.tau_update) == 0
    for name in ("phi", "dphi", "theta", "dtheta"):
        assert np.array_equal(getattr(c.run, name), getattr(run, name)), name


@pytest.mark.parametrize("kw, match", [
    ({"agc_time": -1.0}, "agc_time=-1.0 is not allowed"),
    ({"agc_time": 1e4, "every": 0}, "every=0 is not allowed"),
    ({"agc_time": 1e4, "a1_ref": float("nan")}, "a1_ref=nan is not allowed"),
])
def test_bad_loop_settings_are_refused(params, kw, match):
    with pytest.raises(ParameterError, match=match):
        simulate_agc(params, 100.0, **kw)
