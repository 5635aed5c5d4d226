"""Benchmark of the multiple-scales layer: frequency response and slow-flow transient.

Budgets (issue 3): all branches at 10^4 sigma points <= 0.5 s; a whole slow-flow transient
<= 50 ms. Baselines measured in the same run: a per-sigma numpy.roots loop for the response,
scipy's solve_ivp(RK45) with a numpy right-hand side for the slow flow.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp

from gyroviz import preset
from gyroviz.core import modulation as mod
from gyroviz.core import polynomial
from gyroviz.core.response import frequency_response
from gyroviz.core.slowflow import slow_flow


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def baseline_response(params, sigma) -> None:
    """The textbook route: numpy.roots per sigma, then eigenvalues per state."""
    q0 = mod.coefficients(params, 0.0)
    for s in sigma:
        q = q0.copy()
        q[mod.S1] += s
        q[mod.S2] += s
        poly, g, _P = polynomial.coefficients(q[None, :])
        for u in np.roots(poly[0, ::-1]):
            if abs(u.imag) < 1e-12 * abs(u) and u.real > 0:
                u = u.real
                A2 = np.sqrt(u)
                A1 = (g[0, 0] + g[0, 1] * u) * A2
                np.linalg.eigvals(mod.jacobian(np.array([A1.real, A1.imag, A2, 0.0]), q))


def main() -> None:
    p = preset("paper-small-damping")
    sigma = np.linspace(-3e-4, 3e-4, 10_000)
    frequency_response(p, sigma[:50])                      # compile / warm up
    frequency_response(p, sigma[:50], method="continuation")
    t_poly = median_time(lambda: frequency_response(p, sigma), 5)
    t_cont = median_time(lambda: frequency_response(p, sigma, method="continuation"), 5)
    n_base = 1000
    t_base = median_time(lambda: baseline_response(p, sigma[::10][:n_base]), 3) * len(sigma) / n_base
    b = frequency_response(p, sigma)
    print(f"frequency response, {len(sigma)} sigma, {len(b)} states, {len(b.folds)} folds (paper-small-damping):")
    print(f"  polynomial route    median {t_poly * 1e3:7.1f} ms   (budget 500 ms: {'ok' if t_poly <= 0.5 else 'OVER'})")
    print(f"  continuation route  median {t_cont * 1e3:7.1f} ms   (budget 500 ms: {'ok' if t_cont <= 0.5 else 'OVER'})"
          f"   speed-up x{t_base / t_cont:.1f}")
    print(f"  baseline np.roots loop      {t_base * 1e3:7.1f} ms   (from {n_base} sigma, scaled)"
          f"   speed-up x{t_base / t_poly:.1f}")

    pp = preset("paper")
    slow_flow(pp, 4e5)
    t_sf = median_time(lambda: slow_flow(pp, 4e5), 21)
    q = mod.coefficients(pp)
    tau = np.linspace(0, 4e5, 2001)
    t_sp = median_time(lambda: solve_ivp(lambda t, x: mod.field_real(x, q), (0, 4e5), np.zeros(4), t_eval=tau,
                                         rtol=1e-9, atol=1e-13), 5)
    st = slow_flow(pp, 4e5).stats
    print(f"slow-flow transient, paper, tau 0..4e5 ({st.steps} steps, {st.nfev} evaluations, 2001 samples):")
    print(f"  compiled RK45       median {t_sf * 1e3:7.2f} ms   (budget 50 ms: {'ok' if t_sf <= 0.05 else 'OVER'})")
    print(f"  baseline solve_ivp  median {t_sp * 1e3:7.2f} ms   speed-up x{t_sp / t_sf:.0f}")


if __name__ == "__main__":
    main()
