"""The per-period first-harmonic projection behind every envelope, compiled without the GIL.

A module of its own so that importing `gyroviz.core.steady` (and with it `gyroviz`) does not
import numba; the functions compile (or load from numba's cache) on first use.

The phase factor e^{-i p tau} is split as e^{-i p tau_b} e^{-i p (tau - tau_b)}, tau_b the
start of each period: on the uniform grid the second factor repeats from period to period,
so it is tabulated once (`phase_table`, from the run's first period) and only one sine and
cosine per period are evaluated, not one per sample. A streamed run passes the same table
with every block, so its envelope equals the whole run's bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def phase_table(tau, p, n):
    """(cos, sin) of p (tau_j - tau_0) over the first `n` samples of `tau`."""
    c = np.empty(n)
    s = np.empty(n)
    for j in range(n):
        d = p * (tau[j] - tau[0])
        c[j] = math.cos(d)
        s[j] = math.sin(d)
    return c, s


@njit(cache=True, nogil=True)
def project(tau, phi, theta, p, c, s, m, out):
    """out[0..3, k] = a1, a2, Psi1, Psi2 of the k-th of the m whole periods of len(c) samples
    that start at the first sample of `tau`, `phi`, `theta`."""
    n = len(c)
    for k in range(m):
        b = k * n
        r1 = i1 = r2 = i2 = 0.0
        for j in range(n):
            r1 += phi[b + j] * c[j]
            i1 -= phi[b + j] * s[j]
            r2 += theta[b + j] * c[j]
            i2 -= theta[b + j] * s[j]
        t0 = p * tau[b]
        ct, st = math.cos(t0), -math.sin(t0)
        # A = (r + i im) (ct + i st) / n, the mean of x e^{-i p tau} over the period
        a_re, a_im = (r1 * ct - i1 * st) / n, (r1 * st + i1 * ct) / n
        out[0, k] = 2.0 * math.hypot(a_re, a_im)
        out[2, k] = -math.atan2(a_im, a_re)
        a_re, a_im = (r2 * ct - i2 * st) / n, (r2 * st + i2 * ct) / n
        out[1, k] = 2.0 * math.hypot(a_re, a_im)
        out[3, k] = -math.atan2(a_im, a_re)
