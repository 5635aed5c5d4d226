"""The device preset: mode matching, damping, and a run checked against the slow-flow estimates."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import gyroviz.geometry as G
from gyroviz.core.equations import barriers
from gyroviz.core.simulate import simulate
from gyroviz.presets import get_preset


@pytest.fixture(scope="module")
def design():
    return G.design()


@pytest.fixture(scope="module")
def run(design):
    return simulate(design.params, 1.2e5, model="exact")


def test_preset_is_the_default_design(design):
    assert get_preset("device").params == design.params == G.device_params()


def test_sense_bias_tunes_the_modes_together(design):
    d, p = design.device, design.params
    assert p.w == pytest.approx(1.0, abs=1e-12)
    assert design.f2_bars > design.f1 and 0 < design.sense_bias < 100
    assert design.f1 == pytest.approx(math.sqrt(d.k11 / (d.Ix + d.Jx)) / (2 * math.pi), rel=1e-12)
    # an explicit bias detunes the sense mode by the electrostatic spring it removes
    off = G.design(operation=G.Operation(sense_bias=0.0))
    assert off.f2 == pytest.approx(off.f2_bars, rel=1e-12) and off.params.w > 1.005


def test_damping_and_rate_are_the_operating_point(design):
    op, p = design.operation, design.params
    assert p.c1 == pytest.approx(1 / op.Q1, rel=1e-12)          # c1 = C1/(I0 omega1), C1 = I0 omega1/Q1
    assert p.c2 == pytest.approx(p.w / op.Q2, rel=1e-12)
    assert p.omega_z == pytest.approx(math.radians(op.Omega_z_dps) / design.device.omega1, rel=1e-12)
    assert 1000 <= op.Q1 <= 20000 and 1000 <= op.Q2 <= 20000


def test_run_settles_well_inside_the_wells(design, run):
    p = design.params
    ss = run.steady_state(periods=200)
    phi_b, theta_b = barriers(p)
    assert np.max(np.abs(run.phi)) < 0.05 * phi_b and np.max(np.abs(run.theta)) < 0.05 * theta_b
    # and far from the electrodes: the frame edge stays within a third of the gap
    assert np.max(np.abs(run.phi)) < design.touchdown_angles[0] / 3
    assert math.isfinite(ss.settle_tau_phi) and ss.settle_tau_phi < 0.5 * run.tau[-1]
    assert math.isfinite(ss.settle_tau_theta) and ss.settle_tau_theta < 0.5 * run.tau[-1]
    assert 1e-3 < ss.a1 < 1e-2 and ss.a2 > 0.1 * ss.a1      # visible drive and Coriolis response


def test_steady_amplitudes_match_the_slow_flow(design, run):
    """Matched modes at sigma = 0: the sense is resonant, so (docs/equations.md §5, eqs. 28-29)
    a2 = j3 omega_z a1 / c2, and the drive is a Duffing oscillator whose damping the Coriolis
    back-coupling raises by |j2| j3 omega_z^2 / c2."""
    p = design.params
    ss = run.steady_state(periods=200)
    assert ss.a2 / ss.a1 == pytest.approx(p.j3 * p.omega_z / p.c2, rel=3e-3)
    c_eff = p.c1 - p.j2 * p.j3 * p.omega_z**2 / p.c2
    a1 = brentq(lambda a: a * a * ((p.sigma + 0.375 * p.alpha1 * a * a) ** 2 + (c_eff / 2) ** 2) - p.f0**2 / 4,
                1e-9, 0.1)
    assert ss.a1 == pytest.approx(a1, rel=3e-3)
    # and the softening is visible: the linear response f0/c1 would be much larger
    assert a1 < 0.75 * p.f0 / p.c1
