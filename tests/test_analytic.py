"""The analytic solution (30)-(31): exact derivatives, residuals (Fig. 4) and error (E20)."""

import numpy as np
import pytest

from gyroviz import preset, simulate
from gyroviz.core.analytic import analytic_solution, residuals, solution_error
from gyroviz.core.slowflow import slow_flow


def general(j4=0.5, j2=-1.0):
    return preset("paper").replace(j4=j4, j2=j2, j3=1 - j4 / (j4 - 2 * j2))


@pytest.mark.slow
def test_unpacks_and_derivatives_are_exact():
    p = preset("paper")
    h = 1e-3
    tau = np.arange(1e5, 1e5 + 30.0, h)
    sol = analytic_solution(slow_flow(p, tau=tau))
    phi, theta = sol
    assert phi is sol.phi and theta is sol.theta
    for x, dx, ddx in ((sol.phi, sol.dphi, sol.ddphi), (sol.theta, sol.dtheta, sol.ddtheta)):
        fd1 = (x[2:] - x[:-2]) / (2 * h)
        fd2 = (x[2:] - 2 * x[1:-1] + x[:-2]) / h**2
        assert np.abs(fd1 - dx[1:-1]).max() < 1e-6 * np.abs(dx).max()
        assert np.abs(fd2 - ddx[1:-1]).max() < 1e-5 * np.abs(ddx).max()


def test_residuals_substitute_into_the_cubic_equations():
    # an exact solution of the linear undamped, unforced equations has zero residual
    p = preset("paper").replace(alpha1=0.0, alpha2=0.0, omega_z=0.0, c1=0.0, c2=0.0, f0=0.0, j1=0.0)
    tau = np.linspace(0, 50, 500)
    r = residuals(p, tau, (np.cos(tau), -np.sin(tau), -np.cos(tau)), (2 * np.sin(tau), 2 * np.cos(tau), -2 * np.sin(tau)))
    assert np.abs(r.Delta1).max() < 1e-15 and np.abs(r.Delta2).max() < 1e-15
    # and one that is not a solution does not
    r = residuals(p, tau, (np.cos(tau), -np.sin(tau), np.zeros_like(tau)), (tau * 0, tau * 0, tau * 0))
    assert np.abs(r.Delta1).max() > 0.9


@pytest.mark.slow
def test_corrected_residual_is_far_below_the_printed_eq_26(paper_tau):
    p = preset("paper")
    steady = paper_tau > 1.5e5
    res = {}
    for eq in ("corrected", "paper"):
        r = analytic_solution(slow_flow(p, tau=paper_tau, equations=eq)).residuals()
        res[eq] = np.abs(r.Delta1[steady]).max()
    # the printed (26) lacks the Duffing term 3/8 alpha1 a1^3: an O(eps^3) residual is left
    assert res["corrected"] < 1e-3 * res["paper"]
    assert res["corrected"] < 1e-11


def test_corrected_j4_third_harmonic_is_right():
    # E16: -3 j4/64 (not -j4/32) cancels the 3rd harmonic of the j4 terms in eq. (9)
    p = general()
    tau = np.arange(3e5, 3.02e5, 0.1)
    env = slow_flow(p, tau=tau)
    sol = analytic_solution(env, harmonics="corrected")
    good = np.abs(sol.residuals().Delta1).max()
    bad = np.abs(analytic_solution(env, harmonics="paper").residuals().Delta1).max()
    assert good < 1e-2 * bad
    # and +(1 - j3)/32 a1^2 a2 cos(3 tau + 2 psi1 + psi2) in theta_3 (as printed) cancels the
    # third harmonic of (j3 - 1) theta phi'^2 in eq. (10): without it Delta2 is far larger
    E3 = np.exp(3j * p.p * tau)
    term = ((1 - p.j3) / 4 * env.A1**2 * env.A2 * E3)   # slow A: d/dtau is 3 i p to O(eps^2)
    without = residuals(p, tau, (sol.phi, sol.dphi, sol.ddphi),
                        (sol.theta - term.real, sol.dtheta - (3j * p.p * term).real,
                         sol.ddtheta + 9 * p.p**2 * term.real))
    assert np.abs(sol.residuals().Delta2).max() < 1e-2 * np.abs(without.Delta2).max()


@pytest.mark.slow
def test_error_against_numerical_solution_e20():
    p = preset("paper")
    run = simulate(p, 2.0e5, rtol=1e-10, samples_per_period=16)
    err = solution_error(run)
    assert 0 < err.rel_phi < 1e-3 and 0 < err.rel_theta < 1e-3
    # the printed (26) solves eq. (9) to 1e-8 as well, yet it is off by a large phase drift
    wrong = analytic_solution(slow_flow(p, tau=run.tau, equations="paper"))
    assert solution_error(run, wrong).rel_phi > 30 * err.rel_phi
