"""The step-size control of the compiled integrators: DOP853 for the equations of motion
(`gyroviz.core.dop853`) and RK45 for the slow flow (`gyroviz.core.slowflow`).

Both follow scipy's `solve_ivp`: Hairer's first guess of the starting step (Solving ODE I,
II.4) and the factor a step's error norm gives the next step, bounded by `MIN_FACTOR` and
`MAX_FACTOR`, with a safety factor; after a rejection the step may not grow. The functions
are inlined into the integrators' loops by numba, so sharing them costs nothing per step.
"""

from __future__ import annotations

import math

from numba import njit

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0


@njit(cache=True, inline="always")
def first_step_guess(y0, f0, rtol, atol):
    """(h0, d0, d1): h0 = 0.01 ||y0|| / ||f0|| (1e-6 if either norm is below 1e-5), with
    d0 = ||y0||, d1 = ||f0|| in the RMS norm weighted by 1 / (atol + |y0| rtol).

    `y0` and `f0` are arrays or tuples of equal length.
    """
    n = len(y0)
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol + abs(y0[i]) * rtol
        d0 += (y0[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    return h0, d0, d1


@njit(cache=True, inline="always")
def accepted_factor(err, exponent, rejected):
    """The growth of the next step after an accepted step of error norm `err` < 1; at most 1
    if this step was tried before (`rejected`). `exponent` is -1 / (error estimator order + 1)."""
    factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err**exponent)
    return min(1.0, factor) if rejected else factor


@njit(cache=True, inline="always")
def rejected_factor(err, exponent):
    """The shrink of a step rejected with error norm `err` >= 1 (or nan: the smallest shrink)."""
    return max(MIN_FACTOR, SAFETY * err**exponent) if math.isfinite(err) else MIN_FACTOR
