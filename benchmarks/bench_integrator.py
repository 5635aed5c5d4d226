"""gyroviz's compiled DOP853 against the fastest peer integrators, on one problem.

The paper preset, rtol 1e-10, atol 1e-14, 32 samples per drive period, the same output grid
for every integrator, cubic and exact models. Each figure is the median of ratios measured
pair by pair (peer, gyroviz, peer, gyroviz, ...) in this one process, so a busy machine slows
both sides of a pair alike.

- numbalsoda's `dop853` (Hairer's Fortran DOP853 calling a numba cfunc of the same right-hand
  side): the goal is ratio peer time / gyroviz time >= 1.05. Optional: without the numbalsoda
  package the line says it was skipped.
- scipy's `solve_ivp(method="DOP853")` with a Python right-hand side: the baseline that always
  runs (on a shorter span, since it is about 200 times slower).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from gyroviz import preset, simulate
from gyroviz.core.equations import MODELS, rhs

RTOL, ATOL, SAMPLES_PER_PERIOD = 1e-10, 1e-14, 32
GOAL = 1.05
PERIODS = 3000  # 96 001 samples, about 0.85 M evaluations: tens of ms per run
PAIRS = 41
SCIPY_PERIODS, SCIPY_PAIRS = 100, 3


def numbalsoda_peer(model: str):
    """A function (tau, y0, q) -> y[4, n] by numbalsoda's dop853, or None without numbalsoda."""
    try:
        from numba import carray, cfunc
        from numbalsoda import dop853, lsoda_sig
    except ImportError:
        return None
    code = MODELS[model]

    @cfunc(lsoda_sig)
    def f(t, u, du, p):
        rhs(code, t, carray(u, 4), carray(p, 12), carray(du, 4))

    address = f.address

    def solve(tau, y0, q):
        usol, ok = dop853(address, y0, tau, data=q, rtol=RTOL, atol=ATOL, mxstep=10**9)
        if not ok:
            raise RuntimeError("numbalsoda's dop853 failed")
        return usol.T

    return solve


def scipy_peer(model: str):
    from scipy.integrate import solve_ivp

    from gyroviz.core.equations import rhs_python

    def solve(tau, y0, q, p):
        return solve_ivp(rhs_python(model, p), (0, tau[-1]), y0, method="DOP853", t_eval=tau,
                         rtol=RTOL, atol=ATOL).y

    return solve


def paired(peer, ours, pairs: int) -> tuple[list[float], list[float]]:
    """Times of `peer()` and `ours()` run alternately, `pairs` times each."""
    t_peer, t_ours = [], []
    for i in range(pairs):
        # alternate which side goes first, so neither always runs on a warmer cache
        first, second, a, b = (peer, ours, t_peer, t_ours) if i % 2 == 0 else (ours, peer, t_ours, t_peer)
        t0 = time.perf_counter()
        first()
        t1 = time.perf_counter()
        second()
        t2 = time.perf_counter()
        a.append(t1 - t0)
        b.append(t2 - t1)
    return t_peer, t_ours


def report(name: str, t_peer: list[float], t_ours: list[float], goal: float | None) -> float:
    ratios = sorted(p / o for p, o in zip(t_peer, t_ours))
    med = statistics.median(ratios)
    q1, q3 = ratios[len(ratios) // 4], ratios[(3 * len(ratios)) // 4]
    verdict = "" if goal is None else (f"  goal >= {goal}: " + ("met" if med >= goal else "NOT met"))
    print(f"  {name:<27} peer {statistics.median(t_peer) * 1e3:8.2f} ms  gyroviz "
          f"{statistics.median(t_ours) * 1e3:7.2f} ms  ratio {med:6.3f} (quartiles {q1:.3f}-{q3:.3f}, "
          f"{len(ratios)} pairs){verdict}")
    return med


def main() -> None:
    p = preset("paper")
    q, y0 = p.as_array(), p.y0
    span = PERIODS * p.drive_period
    short = SCIPY_PERIODS * p.drive_period
    met: bool | None = None  # None: numbalsoda not measured
    for model in ("cubic", "exact"):
        run = simulate(p, span, model=model, rtol=RTOL, atol=ATOL, samples_per_period=SAMPLES_PER_PERIOD)
        tau = run.tau
        ours = run.phi, run.dphi, run.theta, run.dtheta
        print(f"{model}: paper preset, tau 0..{tau[-1]:.0f} ({PERIODS} drive periods, {len(tau)} samples, "
              f"{run.stats.nfev} evaluations)")
        nbs = numbalsoda_peer(model)
        if nbs is None:
            print("  numbalsoda dop853            skipped: numbalsoda is not installed (pip install numbalsoda)")
        else:
            y = nbs(tau, y0, q)  # compiles the cfunc's caller outside the timings
            diff = np.max(np.abs(y - np.vstack(ours)))
            t_peer, t_ours = paired(lambda: nbs(tau, y0, q),
                                    lambda: simulate(p, span, model=model, rtol=RTOL, atol=ATOL), PAIRS)
            ok = report("numbalsoda dop853", t_peer, t_ours, GOAL) >= GOAL
            met = ok if met is None else met and ok
            print(f"  {'':<27} max |y_numbalsoda - y_gyroviz| = {diff:.1e}; gyroviz "
                  f"{statistics.median(t_ours) / run.stats.nfev * 1e9:.1f} ns per evaluation")
        sp = scipy_peer(model)
        run_s = simulate(p, short, model=model, rtol=RTOL, atol=ATOL)
        diff = np.max(np.abs(sp(run_s.tau, y0, q, p) - np.vstack([run_s.phi, run_s.dphi, run_s.theta, run_s.dtheta])))
        t_peer, t_ours = paired(lambda: sp(run_s.tau, y0, q, p),
                                lambda: simulate(p, short, model=model, rtol=RTOL, atol=ATOL), SCIPY_PAIRS)
        report(f"scipy DOP853 ({SCIPY_PERIODS} periods)", t_peer, t_ours, None)
        print(f"  {'':<27} max |y_scipy - y_gyroviz| = {diff:.1e}")
    verdict = "not measured (no numbalsoda)" if met is None else "met" if met else "NOT met"
    print(f"integrator goal (>= {GOAL}x numbalsoda dop853 on cubic and exact): {verdict}")


if __name__ == "__main__":
    main()
