"""Slow flow: its equations against the polar form of docs/equations.md, exact linear solutions, the full model."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from gyroviz import preset, simulate
from gyroviz.core import modulation as mod
from gyroviz.core.response import backbone_curve
from gyroviz.core.slowflow import slow_flow
from gyroviz.errors import ParameterError


def general(j4=0.4, j2=-0.8, **kw):
    """A parameter set with every coupling switched on (j3 from the rigid-plate identity)."""
    return preset("paper").replace(j4=j4, j2=j2, j3=1 - j4 / (j4 - 2 * j2), **kw)


def polar_rates(p, s, a1, a2, P1, P2, printed=False):
    """(a1', a1 Psi1', a2', a2 Psi2') typed from docs/equations.md §5 (26)-(29), or the paper's (26)-(27)."""
    D = P1 - P2
    wz, j2, j3, j4 = p.omega_z, p.j2, p.j3, p.j4
    if printed:
        da1 = -0.5 * p.c1 * a1 - j4 / 8 * a1 * a2**2 * np.sin(2 * D) - 0.5 * j2 * wz * a2 * np.cos(D) - 0.5 * p.f0 * np.cos(P1)
        dP1 = (s * a1 - j4 / 8 * a1 * a2**2 * np.cos(2 * D) + 0.5 * j2 * wz * a2 * np.sin(D) + 0.5 * p.f0 * np.sin(P1))
    else:
        da1 = (-0.5 * p.c1 * a1 - j4 / 16 * a1 * a2**2 * np.sin(2 * D) - 0.5 * j2 * wz * a2 * np.cos(D)
               - 0.5 * p.f0 * np.cos(P1))
        dP1 = (s * a1 + 3 / 8 * p.alpha1 * a1**3 + j4 / 8 * a1 * a2**2 - j4 / 16 * a1 * a2**2 * np.cos(2 * D)
               + 0.5 * j2 * wz * a2 * np.sin(D) + 0.5 * p.f0 * np.sin(P1))
    da2 = -0.5 * p.c2 * a2 - 0.5 * j3 * wz * a1 * np.cos(D) + (1 - j3) / 8 * a1**2 * a2 * np.sin(2 * D)
    dP2 = (s * a2 + (1 - j3) / 4 * a1**2 * a2 + 3 / 8 * p.alpha2 * a2**3 + (j3 - 1) / 8 * a1**2 * a2 * np.cos(2 * D)
           - 0.5 * j3 * wz * a1 * np.sin(D))
    return np.array([da1, dP1, da2, dP2])


@pytest.mark.parametrize("equations", ["corrected", "paper"])
def test_complex_form_matches_polar_form(equations):
    p = general()
    rng = np.random.default_rng(3)
    for _ in range(20):
        a1, a2 = rng.uniform(1e-3, 2e-2, 2)
        P1, P2 = rng.uniform(-np.pi, np.pi, 2)
        s = rng.uniform(-3e-4, 3e-4)
        x = mod.from_polar(a1, a2, P1, P2)
        f = mod.field_real(x, mod.coefficients(p, s, equations=equations))
        # A = (a/2) e^{-i Psi}: a' = 2 Re(A' e^{i Psi}), a Psi' = -2 Im(A' e^{i Psi})
        r1 = (f[0] + 1j * f[1]) * np.exp(1j * P1)
        r2 = (f[2] + 1j * f[3]) * np.exp(1j * P2)
        got = np.array([2 * r1.real, -2 * r1.imag, 2 * r2.real, -2 * r2.imag])
        want = polar_rates(p, s, a1, a2, P1, P2, printed=equations == "paper")
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_jacobian_matches_finite_differences():
    p = general(w=1.0002)
    q = mod.coefficients(p, 3e-5)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 4)) * 4e-3
    J = mod.jacobian(x, q)
    h = 1e-8
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        fd = (mod.field_real(x + e, q) - mod.field_real(x - e, q)) / (2 * h)
        assert np.allclose(J[:, :, j], fd, rtol=1e-6, atol=1e-7 * np.abs(J).max())
    # the vectorised rows are the single-state compiled ones, also for one q per state
    f = np.empty(4)
    mod.rhs(x[3], q, f)
    assert np.array_equal(f, mod.field_real(x, np.tile(q, (5, 1)))[3])


def test_linear_slow_flow_equals_matrix_exponential():
    # alpha = 0 makes the slow flow linear, x' = L x + b, solved exactly by expm
    p = preset("paper").replace(alpha1=0.0, alpha2=0.0, sigma=2e-5, phi0=1e-3, dtheta0=-5e-4)
    q = mod.coefficients(p)
    b = mod.field_real(np.zeros(4), q)
    L = mod.jacobian(np.zeros(4), q)
    A10, A20 = mod.initial_amplitudes(p)
    x0 = np.array([A10.real, A10.imag, A20.real, A20.imag])
    xs = np.linalg.solve(L, -b)  # fixed point
    tau = np.array([0.0, 1e3, 3.3e4, 1e5, 2.5e5])
    exact = np.array([expm(L * t) @ (x0 - xs) + xs for t in tau])
    env = slow_flow(p, tau=tau, rtol=1e-11, atol=1e-16)
    assert np.allclose(env.state, exact, rtol=0, atol=1e-9 * np.abs(exact).max())


def test_integrator_matches_scipy_dop853_on_the_nonlinear_flow():
    p = general(sigma=-4e-5)
    q = mod.coefficients(p)
    tau = np.linspace(0, 3e5, 7)
    ref = solve_ivp(lambda t, x: mod.field_real(x, q), (0, tau[-1]), np.zeros(4), method="DOP853",
                    t_eval=tau, rtol=1e-12, atol=1e-17).y.T
    got = slow_flow(p, tau=tau).state
    assert np.abs(got - ref).max() < 1e-7 * np.abs(ref).max()


def test_initial_state_follows_eq_11():
    p = preset("paper").replace(phi0=2e-3, dphi0=-1e-3, theta0=-5e-4, dtheta0=7e-4, sigma=1e-4)
    e = slow_flow(p, 1e4)
    # phi ~ a1 cos(p tau - Psi1): phi(0) = a1 cos Psi1, phi'(0) = p a1 sin Psi1
    assert e.a1[0] * math.cos(e.Psi1[0]) == pytest.approx(p.phi0, rel=1e-12)
    assert p.p * e.a1[0] * math.sin(e.Psi1[0]) == pytest.approx(p.dphi0, rel=1e-12)
    assert e.a2[0] * math.cos(e.Psi2[0]) == pytest.approx(p.theta0, rel=1e-12)
    assert p.p * e.a2[0] * math.sin(e.Psi2[0]) == pytest.approx(p.dtheta0, rel=1e-12)
    assert np.allclose(e.psi1, p.sigma * e.tau - e.Psi1)


@pytest.fixture(scope="module")
def paper_run():
    return simulate(preset("paper"), 3.0e5, rtol=1e-9, samples_per_period=16)


def test_envelope_matches_full_model_from_rest(paper_run):
    env = paper_run.envelope()
    e = slow_flow(paper_run.params, tau=env.tau)
    assert e.a1[0] < 1e-4 and np.all(np.isfinite(e.Psi1))  # a start from rest is regular
    for mine, ref in ((e.a1, env.a1), (e.a2, env.a2)):
        assert np.max(np.abs(mine - ref)) / ref[-1] < 1e-3


def test_envelope_matches_full_model_in_free_beating():
    # f0 = 0 and a deflected drive mode: the energy swings to the sense mode and back
    p = preset("beating")
    run = simulate(p, 2.0e5, rtol=1e-9, samples_per_period=16)
    env = run.envelope()
    e = slow_flow(p, tau=env.tau)
    assert env.a2.max() > 0.5 * p.phi0  # it does beat
    for mine, ref in ((e.a1, env.a1), (e.a2, env.a2)):
        assert np.max(np.abs(mine - ref)) < 1e-3 * p.phi0


@pytest.mark.parametrize("j1,j2,j4", [(0.0, -1.0, 0.0), (0.3, -0.7, 0.5)])
def test_refined_shift_gives_exact_linear_normal_modes(j1, j2, j4):
    # docs/equations.md §5: with the O(omega_z^2) shifts the slow flow has the exact linear
    # normal-mode frequencies (sqrt(1 + wz^2/4) -+ wz/2 in the Sec. 5 case), to O(wz^4);
    # checked against the eigenvalues of the linear part of eqs. (9)-(10)
    wz = 0.02
    p = general(j4=j4, j2=j2, omega_z=wz, j1=j1) if j4 else preset("paper").replace(omega_z=wz, j1=j1)
    k1, k2 = 1 + j1 * wz**2, p.w**2 + (1 - p.j3) * wz**2
    K = np.array([[0, 1, 0, 0], [-k1, 0, 0, -p.j2 * wz], [0, 0, 0, 1], [0, -p.j3 * wz, -k2, 0]])
    nu = np.sort(np.abs(np.linalg.eigvals(K).imag))[::2]  # the two positive frequencies
    for refined, tol in ((True, 1e-7), (False, None)):
        bb = backbone_curve(p, 1e-7, refined=refined, n=3)
        sig = np.sort([bb.sigma[bb.mode == m][0] for m in (0, 1)])
        err = np.abs(sig - (nu - 1)).max()
        if refined:
            assert err < tol
        else:
            assert err > 100 * 1e-7  # unrefined is off by ~ wz^2 / 8


@pytest.mark.slow
@pytest.mark.parametrize("w", [0.98, 0.99, 1.01, 1.02])
def test_mistuned_sense_mode_matches_the_full_model(w):
    """The sense detuning sigma - (w^2 - 1)/2 against the integrated cubic model: the steady a2
    of a mistuned sense mode to 1e-5 (the first-order sigma - (w - 1) is off by 0.5-1 %)."""
    p = preset("paper").replace(w=w)
    ss = simulate(p, 4e5).steady_state(periods=200)
    assert ss.settled
    e = slow_flow(p, 4e5)
    assert e.a2[-1] == pytest.approx(ss.a2, rel=1e-5)
    assert e.a1[-1] == pytest.approx(ss.a1, rel=2e-5)
    first_order = mod.coefficients(p)
    first_order[mod.S2] = p.sigma - (w - 1)
    assert abs(first_order[mod.S2] - mod.coefficients(p)[mod.S2]) == pytest.approx((w - 1) ** 2 / 2)


def test_bad_arguments_are_refused():
    with pytest.raises(ParameterError, match="tau"):
        slow_flow(preset("paper"), -1.0)
    with pytest.raises(ParameterError, match="tau"):
        slow_flow(preset("paper"), tau=[3.0, 1.0])
    with pytest.raises(ParameterError, match="equations='printed' is not allowed"):
        slow_flow(preset("paper"), 10.0, equations="printed")
