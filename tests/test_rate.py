"""Time-varying input rate: the Euler-torque equations, their cubic truncation, the profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyroviz.core.equations import rate_code, rhs_rate
from gyroviz.core.params import Device, Params
from gyroviz.core.rate import RateProfile, read_table
from gyroviz.core.simulate import simulate
from gyroviz.errors import ParameterError

# a rigid gimbal and plate with every j nonzero (Jz != Jx, so j4 != 0 and j3 != 1)
DEVICE = Device(Ix=2.0, Iy=1.3, Iz=2.9, Jx=0.7, Jy=0.9, Jz=1.2, k11=5.4, k12=1.1, k21=2.5, k22=0.6,
                C1=0.02, C2=0.03, M0=0.1, P=1.5, Omega_z=0.0)


def _lagrange_accelerations():
    """Phi'', Theta'' of Lagrange's equations derived here from the rotation matrices
    R = Rz(psi) Rx(Phi) Ry(Theta), psi' = Omega_z(t), as a numeric function of the state."""
    sp = pytest.importorskip("sympy")
    t = sp.symbols("t")
    Phi, Th, psi = (sp.Function(n)(t) for n in ("Phi", "Theta", "psi"))
    Rz = sp.Matrix([[sp.cos(psi), -sp.sin(psi), 0], [sp.sin(psi), sp.cos(psi), 0], [0, 0, 1]])
    Rx = sp.Matrix([[1, 0, 0], [0, sp.cos(Phi), -sp.sin(Phi)], [0, sp.sin(Phi), sp.cos(Phi)]])
    Ry = sp.Matrix([[sp.cos(Th), 0, sp.sin(Th)], [0, 1, 0], [-sp.sin(Th), 0, sp.cos(Th)]])

    def body_rate(R):
        W = sp.simplify(R.T * R.diff(t))
        return sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])

    d = DEVICE
    w1, w = body_rate(Rz * Rx), body_rate(Rz * Rx * Ry)
    T = sp.Rational(1, 2) * (d.Ix * w1[0] ** 2 + d.Iy * w1[1] ** 2 + d.Iz * w1[2] ** 2
                             + d.Jx * w[0] ** 2 + d.Jy * w[1] ** 2 + d.Jz * w[2] ** 2)
    V = d.k11 * Phi**2 / 2 - d.k12 * Phi**4 / 4 + d.k21 * Th**2 / 2 - d.k22 * Th**4 / 4
    L = T - V
    eqs = []
    for q, force in ((Phi, d.M0 * sp.sin(d.P * t) - d.C1 * Phi.diff(t)), (Th, -d.C2 * Th.diff(t))):
        eqs.append(L.diff(q.diff(t)).diff(t) - L.diff(q) - force)
    s = sp.symbols("phi dphi ddphi th dth ddth W dW ddW")
    subs = [(psi.diff(t, 3), s[8]), (psi.diff(t, 2), s[7]), (psi.diff(t), s[6]),
            (Phi.diff(t, 2), s[2]), (Phi.diff(t), s[1]), (Th.diff(t, 2), s[5]), (Th.diff(t), s[4]),
            (Phi, s[0]), (Th, s[3])]
    eqs = [e.subs(subs) for e in eqs]
    assert all(not e.has(s[8]) for e in eqs)
    f = sp.lambdify((t, s[0], s[1], s[3], s[4], s[6], s[7], s[2], s[5]), eqs, "math")

    def accelerations(tt, phi, dphi, th, dth, W, dW):
        # the equations are linear in the accelerations: solve the 2x2 system numerically
        r0 = np.array(f(tt, phi, dphi, th, dth, W, dW, 0.0, 0.0))
        M = np.column_stack([np.array(f(tt, phi, dphi, th, dth, W, dW, *e)) - r0 for e in ((1, 0), (0, 1))])
        return np.linalg.solve(M, -r0)

    return accelerations


def test_the_euler_torque_terms_are_those_of_lagranges_equations_with_a_turning_substrate():
    acc = _lagrange_accelerations()
    p = DEVICE.to_params()
    w1 = p.omega1
    rate = RateProfile.sine(0.3, 0.7, w0=0.2)
    q = p.as_array()
    out = np.empty(4)
    rng = np.random.default_rng(1)
    for _ in range(6):
        tau = rng.uniform(0.5, 8.0)
        y = rng.uniform(-0.6, 0.6, 4)
        wz, dwz = rate.evaluate(tau)
        ref = acc(tau / w1, y[0], y[1] * w1, y[2], y[3] * w1, wz * w1, dwz * w1 * w1)
        rhs_rate(rate_code("exact", rate), tau, y, q, rate.packed, out)
        np.testing.assert_allclose(np.array([out[1], out[3]]) * w1 * w1, ref, rtol=1e-11, atol=1e-12)


def test_the_cubic_rate_model_is_the_exact_one_to_third_order_in_angles_rates_and_rate_changes():
    p = DEVICE.to_params()
    q = p.as_array()
    errors = []
    for eps in (0.02, 0.01):
        # angles, angular rates, omega_z and d omega_z/d tau all of order eps
        rate = RateProfile.sine(0.8 * eps, 1.3, w0=0.5 * eps)
        y = eps * np.array([0.7, -0.4, 0.5, 0.9])
        e, c = np.empty(4), np.empty(4)
        rhs_rate(rate_code("exact", rate), 0.9, y, q, rate.packed, e)
        rhs_rate(rate_code("cubic", rate), 0.9, y, q, rate.packed, c)
        errors.append(np.abs(e - c).max())
        assert abs(rate.derivative(0.9)) > 0.3 * eps  # the Euler torque takes part
    assert 13.0 < errors[0] / errors[1] < 19.0  # O(eps^4): a dropped eps^2 or eps^3 term gives 4 or 8


@pytest.mark.parametrize("model", ["cubic", "exact"])
def test_a_constant_profile_gives_the_constant_rate_run_bit_for_bit(model):
    p = Params(omega_z=0.01, phi0=0.1, theta0=0.05, c1=1e-3, c2=2e-3, f0=1e-3, j1=0.3, j2=-0.8, j3=0.8, j4=0.4)
    a = simulate(p, 300.0, model=model, progress=False)
    b = simulate(p, 300.0, model=model, progress=False, rate=RateProfile.constant(p.omega_z))
    for name in ("phi", "dphi", "theta", "dtheta"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.stats.nfev == b.stats.nfev


def test_a_varying_rate_run_matches_scipy_on_the_same_equations():
    from scipy.integrate import solve_ivp

    from gyroviz.core.equations import rhs_python

    p = Params(omega_z=0.0, phi0=0.1, c1=1e-3, c2=2e-3, f0=1e-3, j1=0.3, j2=-0.8, j3=0.8, j4=0.4)
    rate = RateProfile.step(0.0, 0.05, rise=30.0, tau0=10.0)
    run = simulate(p, 120.0, model="exact", progress=False, rate=rate, rtol=1e-12, atol=1e-15)
    ref = solve_ivp(rhs_python("exact", p, rate), (0, run.tau[-1]), p.y0, method="DOP853", t_eval=run.tau,
                    rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(run.theta, ref.y[2], atol=2e-10)
    # and it is not the constant-rate run: the step turned theta on
    assert np.abs(run.theta).max() > 1e-3


@pytest.mark.parametrize("nu", [0.02, 0.9])  # series within a step, and the library's sine
def test_a_sine_rate_run_matches_scipy_with_the_librarys_sine(nu):
    from scipy.integrate import solve_ivp

    from gyroviz.core.equations import rhs_python

    p = Params(omega_z=0.0, phi0=0.1, c1=1e-3, c2=2e-3, f0=1e-3, j1=0.3, j2=-0.8, j3=0.8, j4=0.4)
    rate = RateProfile.sine(0.05, nu, w0=0.01, tau0=7.0)
    run = simulate(p, 150.0, model="cubic", progress=False, rate=rate, rtol=1e-12, atol=1e-15)
    ref = solve_ivp(rhs_python("cubic", p, rate), (0, run.tau[-1]), p.y0, method="DOP853", t_eval=run.tau,
                    rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(run.theta, ref.y[2], atol=2e-10)
    np.testing.assert_allclose(run.phi, ref.y[0], atol=2e-10)
    assert np.abs(run.theta).max() > 1e-3


def test_the_stage_series_of_a_sine_are_the_librarys_sine_and_cosine():
    from numba import njit

    from gyroviz.core.rate import SERIES_MAX, SINE, rate_at, rate_at_stage, step_phase

    @njit
    def stages(t, h, c, r):
        step = step_phase(SINE, t, h, r)
        w, dw = np.empty(c.size), np.empty(c.size)
        for i in range(c.size):
            w[i], dw[i] = rate_at_stage(SINE, t + c[i] * h, r, step)
        return step[0], w, dw

    import mpmath

    a, nu, w0, tau0 = 0.3, 1.7e-3, 0.1, 2.0
    rate = RateProfile.sine(a, nu, w0=w0, tau0=tau0)
    r = tuple(rate.packed)
    rng = np.random.default_rng(3)
    c = np.linspace(0.0, 1.0, 17)
    eps = np.finfo(float).eps
    with mpmath.workdps(40):
        for t in rng.uniform(2.0, 5e4, 100):
            h = SERIES_MAX / nu * rng.uniform(0.1, 1.0)
            used, w, dw = stages(t, h, c, r)
            assert used == 1.0
            for tau, wi, dwi in zip(t + c * h, w, dw):
                phase = mpmath.mpf(nu) * (mpmath.mpf(tau) - tau0)
                # the rounding of a phase of size |phase| bounds what any float evaluation can do
                bound = 4 * eps * (1 + float(phase))
                assert abs(wi - float(w0 + a * mpmath.sin(phase))) <= a * bound
                assert abs(dwi - float(a * nu * mpmath.cos(phase))) <= a * nu * bound
            lib = np.array([rate_at(tau, rate.packed) for tau in t + c * h])
            np.testing.assert_allclose(w, lib[:, 0], rtol=0, atol=8 * a * eps * (1 + nu * t))
    # a step longer than SERIES_MAX of phase, or one beginning before tau0, takes the library's sine
    assert stages(10.0, 2 * SERIES_MAX / 1.7e-3, c, r)[0] == 0.0
    assert stages(1.9, 1.0, c, r)[0] == 0.0


def test_profile_derivatives_are_the_derivatives_of_the_profiles():
    profiles = [RateProfile.step(0.1, -0.2, rise=3.0, tau0=1.0), RateProfile.ramp(0.0, 1.0, 4.0, tau0=2.0),
                RateProfile.sine(0.5, 2.0, w0=0.1, tau0=0.5),
                RateProfile.chirp(0.4, 0.5, 3.0, duration=5.0, w0=0.2, tau0=1.0),
                RateProfile.table([0.0, 1.0, 2.5, 7.0], [0.0, 0.3, -0.1, 0.4])]
    tau = np.linspace(0.013, 9.0, 397)
    h = 1e-6
    for r in profiles:
        numeric = (r(tau + h) - r(tau - h)) / (2 * h)
        np.testing.assert_allclose(r.derivative(tau), numeric, atol=1e-6, err_msg=repr(r))
        lo, hi = r.extent
        values = r(np.linspace(0, 12, 20001))
        assert lo - 1e-12 <= values.min() and values.max() <= hi + 1e-12
        from scipy.integrate import quad

        psi = r.psi(np.linspace(0.0, 9.0, 3001))
        exact, _ = quad(r, 0.0, 9.0, points=[1.0, 2.0, 2.5, 4.0, 6.0, 7.0], limit=200)
        assert psi[-1] == pytest.approx(exact, abs=1e-6)


def test_physical_units_map_to_omega_z_and_tau():
    omega1 = 2 * math.pi * 6780.0
    r = RateProfile.physical("step", omega1, unit="deg/s", w0=0.0, w1=100.0, rise=0.01, t0=0.002)
    assert r.values["w1"] == pytest.approx(100 * math.pi / 180 / omega1)
    assert r.values["rise"] == pytest.approx(0.01 * omega1)
    s = RateProfile.physical("sine", omega1, unit="rad/s", amplitude=1.0, freq=50.0)
    assert s.values["nu"] == pytest.approx(2 * math.pi * 50 / omega1)


def test_tables_from_csv_and_toml(tmp_path):
    omega1 = 1000.0
    csv = tmp_path / "r.csv"
    csv.write_text("t,rate\n0,0\n0.5,10\n1.0,10\n")
    toml = tmp_path / "r.toml"
    toml.write_text('unit = "rad/s"\nt = [0.0, 0.5, 1.0]\nrate = [0.0, 1.0, 1.0]\n')
    a, b = read_table(csv, omega1), read_table(toml, omega1)
    assert a(250.0) == pytest.approx(5 * math.pi / 180 / omega1)
    assert b(250.0) == pytest.approx(0.5 / omega1)


@pytest.mark.parametrize("make, match", [
    (lambda: RateProfile.step(0.0, 1e-4, rise=-5.0), "rise time -5.0 is not allowed: it must be > 0"),
    (lambda: RateProfile.table([0.0, 2.0, 1.0], [0, 1, 2]), "time 1.0 in row 3 does not follow 2.0"),
    (lambda: RateProfile.sine(float("nan"), 1.0), "amplitude=nan is not allowed"),
    (lambda: RateProfile.table([0.0, 1.0], [0.0, float("nan")]), "rate nan in row 2 is not allowed"),
    (lambda: RateProfile.from_spec({"kind": "square"}), "kind='square' is not allowed"),
])
def test_bad_profiles_get_one_clear_line(make, match):
    with pytest.raises(ParameterError, match=match):
        make()


def test_a_bad_csv_row_is_named(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("t,rate\n0,0\n1,abc\n")
    with pytest.raises(ParameterError, match=r"row 2 \['1', 'abc'\] is not two numbers"):
        read_table(f, 1000.0)
