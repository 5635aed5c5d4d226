"""Compiled DOP853 vs scipy's solve_ivp(DOP853) with a Python right-hand side.

Paper case, equal rtol/atol (1e-10/1e-14), the same span of tau for both. Target: >= 100x,
<= 60 ns per RHS evaluation.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp

from gyroviz import preset, simulate

RTOL, ATOL = 1e-10, 1e-14


def python_rhs(model: str, p):
    """The equations of gyroviz.core.equations in plain Python, as a scipy user would write them."""
    wz, f0, c1, c2, a1, a2 = p.omega_z, p.f0, p.c1, p.c2, p.alpha1, p.alpha2
    j1, j2, j3, j4, w2, P = p.j1, p.j2, p.j3, p.j4, p.w**2, p.p
    sin, cos = math.sin, math.cos

    def cubic(tau, y):
        phi, dphi, th, dth = y
        ddth = (-(w2 + (1 - j3) * wz**2) * th + a2 * th**3 - c2 * dth - j3 * wz * dphi
                - (j3 - 1) * th * dphi**2)
        ddphi = (f0 * sin(P * tau) - (1 + j1 * wz**2) * phi + a1 * phi**3 - c1 * dphi
                 - j2 * wz * dth - j4 * th * dth * dphi) / (1 + 0.5 * j4 * th**2)
        return [dphi, ddphi, dth, ddth]

    def exact(tau, y):
        phi, dphi, th, dth = y
        s2, c2t = sin(2 * th), cos(2 * th)
        sth2, sp, cp, k = 0.5 * (1 - c2t), sin(phi), cos(phi), 1 - j3
        ddphi = (f0 * sin(P * tau) - 0.5 * j4 * s2 * dth * dphi - wz * cp * dth * (j2 - j4 * sth2)
                 - wz**2 * sp * cp * (j1 - 0.5 * j4 * sth2) - phi + a1 * phi**3 - c1 * dphi) / (1 + 0.5 * j4 * sth2)
        ddth = (-wz * cp * dphi * (1 - k * c2t) + 0.5 * k * s2 * dphi**2 - 0.5 * k * s2 * cp**2 * wz**2
                - w2 * th + a2 * th**3 - c2 * dth)
        return [dphi, ddphi, dth, ddth]

    return cubic if model == "cubic" else exact


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def main() -> None:
    p = preset("paper")
    simulate(p, 10.0)
    simulate(p, 10.0, model="exact")  # compile (or load the cache) outside the timings
    span = 2 * math.pi * 300  # 300 drive periods: scipy takes seconds here
    for model in ("cubic", "exact"):
        run = simulate(p, span, model=model, rtol=RTOL, atol=ATOL)
        tau = run.tau
        t_gv, _ = median_time(lambda: simulate(p, span, model=model, rtol=RTOL, atol=ATOL), 15)
        t_sp, _ = median_time(lambda: solve_ivp(python_rhs(model, p), (0, tau[-1]), p.y0, method="DOP853",
                                                t_eval=tau, rtol=RTOL, atol=ATOL), 3)
        ref = solve_ivp(python_rhs(model, p), (0, tau[-1]), p.y0, method="DOP853", t_eval=tau, rtol=RTOL, atol=ATOL)
        diff = max(np.max(np.abs(run.phi - ref.y[0])), np.max(np.abs(run.theta - ref.y[2])))
        long = simulate(p, 4e5, model=model, rtol=RTOL, atol=ATOL)
        ns = [simulate(p, 4e5, model=model, rtol=RTOL, atol=ATOL).stats for _ in range(3)] + [long.stats]
        ns_per_eval = statistics.median(s.elapsed_s / s.nfev * 1e9 for s in ns)
        print(f"{model:>5}: tau 0..{tau[-1]:.0f}  gyroviz {t_gv * 1e3:7.2f} ms (median of 15, nfev {run.stats.nfev})"
              f"  solve_ivp {t_sp:6.2f} s (median of 3, nfev {ref.nfev})  ratio {t_sp / t_gv:6.0f}x"
              f"  max |diff| {diff:.1e}")
        print(f"       paper run tau 0..4e5: {ns_per_eval:.1f} ns per RHS evaluation (median of 4, "
              f"{long.stats.nfev / 1e6:.1f} M evaluations, {statistics.median(s.elapsed_s for s in ns):.2f} s)")


if __name__ == "__main__":
    main()
