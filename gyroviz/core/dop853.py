"""A compiled DOP853 (Dormand-Prince 8(5,3)) with 7th-order dense output on a fixed grid.

The algorithm, coefficients, error norm and step control are those of
`scipy.integrate.solve_ivp(method="DOP853")` (Hairer, Norsett & Wanner, Solving ODE I, II.5),
so equal rtol/atol give comparable accuracy; here the whole loop runs in numba and the
solution is only kept at the output grid tau_k = k * dtau, k = 0 .. n-1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from gyroviz.core import dop853_coefficients as _dc

from gyroviz.core.equations import rhs

A = np.ascontiguousarray(_dc.A, dtype=np.float64)  # 16 x 16, stages 13-15 for dense output
B = np.ascontiguousarray(_dc.B, dtype=np.float64)
C = np.ascontiguousarray(_dc.C, dtype=np.float64)
E3 = np.ascontiguousarray(_dc.E3, dtype=np.float64)
E5 = np.ascontiguousarray(_dc.E5, dtype=np.float64)
D = np.ascontiguousarray(_dc.D, dtype=np.float64)  # 4 x 16

N = 4
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
ERROR_EXPONENT = -1.0 / 8.0

# status codes of `integrate`
RUNNING, DONE, ESCAPED, STEP_TOO_SMALL = 0, 1, 2, 3
# indices of the `stats` vector
STEPS, REJECTED, NFEV = 0, 1, 2


@njit(cache=True, inline="always")
def _combine(a, K, s, y, h, out):
    """out = y + h * sum_{j<s} a[j] K[j], with the four state lanes as scalars (no allocation)."""
    a0 = a1 = a2 = a3 = 0.0
    for j in range(s):
        aj = a[j]
        a0 += aj * K[j, 0]
        a1 += aj * K[j, 1]
        a2 += aj * K[j, 2]
        a3 += aj * K[j, 3]
    out[0] = y[0] + h * a0
    out[1] = y[1] + h * a1
    out[2] = y[2] + h * a2
    out[3] = y[3] + h * a3


@njit(cache=True)
def initial_step(model, q, t0, y0, f0, t_end, rtol, atol):
    """Hairer's starting step (as scipy's `select_initial_step`, order 7)."""
    d0 = 0.0
    d1 = 0.0
    for i in range(N):
        sc = atol + abs(y0[i]) * rtol
        d0 += (y0[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = math.sqrt(d0 / N)
    d1 = math.sqrt(d1 / N)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_end - t0)
    y1 = np.empty(N)
    f1 = np.empty(N)
    for i in range(N):
        y1[i] = y0[i] + h0 * f0[i]
    rhs(model, t0 + h0, y1, q, f1)
    d2 = 0.0
    for i in range(N):
        sc = atol + abs(y0[i]) * rtol
        d2 += ((f1[i] - f0[i]) / sc) ** 2
    d2 = math.sqrt(d2 / N) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, t_end - t0)


@njit(cache=True, nogil=True)
def integrate(model, q, state, out, dtau, k_stop, rtol, atol, limits, stats):
    """Advance until the output columns `out[:, :k_stop]` are filled (or the run fails).

    `state` = [tau, h, k_next, y0..y3, f0..f3] is read and updated in place, so a long run is
    integrated in pieces (for the progress bar) without ever holding more than `out`.
    `out[:, k]` receives y(k * dtau), so each state component is one contiguous row. `limits` = (|phi|, |theta|) beyond which the motion counts
    as escaped. Returns a status code (RUNNING, DONE, ESCAPED, STEP_TOO_SMALL).
    """
    n_out = out.shape[1]
    t_end = (n_out - 1) * dtau
    t = state[0]
    h_abs = state[1]
    k = int(state[2])
    y = state[3:7].copy()
    f = state[7:11].copy()
    K = np.zeros((16, N))
    ys = np.empty(N)
    y_new = np.empty(N)
    F = np.empty((7, N))
    zero = np.zeros(N)
    err5 = np.empty(N)
    err3 = np.empty(N)
    status = RUNNING
    while k < k_stop:
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        h_abs = max(h_abs, min_step)
        rejected = False
        while True:
            if h_abs < min_step or not math.isfinite(h_abs):
                status = STEP_TOO_SMALL
                break
            t_new = t + h_abs
            if t_new > t_end:
                t_new = t_end
            h = t_new - t
            h_abs = abs(h)
            # the 12 stages of the step
            for i in range(N):
                K[0, i] = f[i]
            for s in range(1, 12):
                _combine(A[s], K, s, y, h, ys)
                rhs(model, t + C[s] * h, ys, q, K[s])
            _combine(B, K, 12, y, h, y_new)
            rhs(model, t + h, y_new, q, K[12])
            stats[NFEV] += 12
            # scipy's combined 5th/3rd-order error norm
            _combine(E5, K, 13, zero, 1.0, err5)
            _combine(E3, K, 13, zero, 1.0, err3)
            e5 = 0.0
            e3 = 0.0
            for i in range(N):
                sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                e5 += (err5[i] / sc) ** 2
                e3 += (err3[i] / sc) ** 2
            if e5 == 0.0 and e3 == 0.0:
                err = 0.0
            else:
                err = h_abs * e5 / math.sqrt((e5 + 0.01 * e3) * N)
            if err < 1.0:
                factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err**ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            if not math.isfinite(err):
                h_abs *= MIN_FACTOR
            else:
                h_abs *= max(MIN_FACTOR, SAFETY * err**ERROR_EXPONENT)
            rejected = True
            stats[REJECTED] += 1
        if status != RUNNING:
            break
        stats[STEPS] += 1
        # dense output for the grid points inside (t, t_new]
        if k < n_out and k * dtau <= t_new:
            for s in range(13, 16):
                _combine(A[s], K, s, y, h, ys)
                rhs(model, t + C[s] * h, ys, q, K[s])
            stats[NFEV] += 3
            for i in range(N):
                dy = y_new[i] - y[i]
                F[0, i] = dy
                F[1, i] = h * K[0, i] - dy
                F[2, i] = 2.0 * dy - h * (K[12, i] + K[0, i])
            for r in range(4):
                _combine(D[r], K, 16, zero, h, F[3 + r])
            while k < n_out and k * dtau <= t_new:
                x = (k * dtau - t) / h
                for i in range(N):
                    v = 0.0
                    for r in range(6, -1, -1):
                        v += F[r, i]
                        if (6 - r) % 2 == 0:
                            v *= x
                        else:
                            v *= 1.0 - x
                    out[i, k] = y[i] + v
                k += 1
        t = t_new
        for i in range(N):
            y[i] = y_new[i]
            f[i] = K[12, i]
        if (not math.isfinite(y[0]) or not math.isfinite(y[2])
                or abs(y[0]) > limits[0] or abs(y[2]) > limits[1]):
            status = ESCAPED
            break
    if status == RUNNING and k >= n_out:
        status = DONE
    state[0] = t
    state[1] = h_abs
    state[2] = k
    state[3:7] = y
    state[7:11] = f
    return status


@njit(cache=True)
def start(model, q, y0, t_end, rtol, atol, stats):
    """The initial `state` vector of `integrate`."""
    f0 = np.empty(N)
    rhs(model, 0.0, y0, q, f0)
    stats[NFEV] += 2
    h = initial_step(model, q, 0.0, y0, f0, t_end, rtol, atol)
    state = np.empty(11)
    state[0] = 0.0
    state[1] = h
    state[2] = 0
    state[3:7] = y0
    state[7:11] = f0
    return state
