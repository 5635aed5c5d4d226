"""Steady states of the special case j4 = 0 (so j3 = 1) as the real roots of one polynomial.

With kappa = 1 - j3 = 0 the sense equation A2' = 0 is linear in A1:
    A1 = g A2,   g = -(c2 + i (2 s2 + 3 alpha2 u)) / (j3 omega_z),   u = |A2|^2.
In the gauge A2 = sqrt(u) the drive equation reads sqrt(u) P(u) = (f0/4) e^{i chi} with
    P = (-i (s1 + 3/2 g1 u |g|^2 + h1 u/2) - c1/2) g + (i/4) h2 u conj(g) - j2 omega_z / 2,
so every steady state is a positive root of the degree-9 real polynomial u |P(u)|^2 - f0^2/16
(the paper's (32)-(33) in one unknown), and the phase follows from chi. Vectorised over sigma.
"""

from __future__ import annotations

import numpy as np

from gyroviz.core import modulation as mod


def applicable(q0: np.ndarray) -> bool:
    """True where the elimination holds: kappa = 0 and a nonzero Coriolis coupling j3 omega_z."""
    return q0[mod.KAP] == 0.0 and q0[mod.K3] != 0.0


def _mul(a, b):
    """Product of polynomials stored low-to-high along the last axis (rows broadcast)."""
    n, m = a.shape[-1], b.shape[-1]
    shape = (*np.broadcast_shapes(a.shape[:-1], b.shape[:-1]), n + m - 1)
    out = np.zeros(shape, dtype=np.result_type(a, b))
    for i in range(n):
        out[..., i:i + m] += a[..., i:i + 1] * b
    return out


def _add(*ps):
    n = max(p.shape[-1] for p in ps)
    shape = (*np.broadcast_shapes(*(p.shape[:-1] for p in ps)), n)
    out = np.zeros(shape, dtype=complex)
    for p in ps:
        out[..., :p.shape[-1]] += p
    return out


def coefficients(q: np.ndarray):
    """For coefficient rows q (n, 12): the polynomial (n, 10) in u, and g, P as polynomials."""
    s1, s2, g1, al2, h1 = q[:, mod.S1], q[:, mod.S2], q[:, mod.G1], q[:, mod.AL2], q[:, mod.H1]
    h2, c1, c2, k2, k3, f0 = q[:, mod.H2], q[:, mod.C1], q[:, mod.C2], q[:, mod.K2], q[:, mod.K3], q[:, mod.F0]
    n = len(q)
    g = np.stack([-(c2 + 2j * s2) / k3, -3j * al2 / k3 * np.ones(n)], axis=-1)
    gb = g.conj()
    u = np.zeros((n, 2), dtype=complex)
    u[:, 1] = 1.0
    R = _mul(u, _mul(g, gb))                     # |A1|^2, degree 3
    inner = _add((-1j * s1 - 0.5 * c1)[:, None], (-1.5j * g1)[:, None] * R, (-0.5j * h1)[:, None] * u)
    P = _add(_mul(inner, g), (0.25j * h2)[:, None] * _mul(u, gb), (-0.5 * k2)[:, None].astype(complex))
    poly = _mul(u, _mul(P, P.conj())).real
    poly[:, 0] -= f0**2 / 16.0
    return poly, g, P


def _polyval(c, x):
    """Evaluate rows of low-to-high coefficients c (n, d+1) at x (n,) or (n, k)."""
    x = np.asarray(x)
    out = np.zeros(np.broadcast_shapes(c.shape[:1] + (1,) * (x.ndim - 1), x.shape), dtype=np.result_type(c, x))
    cc = c.reshape(c.shape[:1] + (1,) * (x.ndim - 1) + c.shape[1:])
    for k in range(c.shape[-1] - 1, -1, -1):
        out = out * x + cc[..., k]
    return out


def steady_states(q: np.ndarray, u_scale: float):
    """All steady states for coefficient rows q (n, 12).

    Returns (row, x): `row` (m,) says which input row each state belongs to, x (m, 4) the states.
    """
    poly, g, P = coefficients(q)
    c = poly * u_scale ** np.arange(poly.shape[1])           # in U = u / u_scale
    size = np.abs(c).max(axis=0)
    deg = int(np.flatnonzero(size > 1e-13 * size.max())[-1])
    c = c[:, :deg + 1]
    monic = c[:, :-1] / c[:, -1:]
    comp = np.zeros((len(q), deg, deg))
    comp[:, 0, :] = -monic[:, ::-1]
    comp[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
    roots = np.linalg.eigvals(comp)                            # (n, deg)
    # nearly double roots near a fold come out as pairs with small imaginary parts: keep the
    # candidates, polish their real parts, and let the residual decide
    cand = (np.abs(roots.imag) <= 1e-5 * np.maximum(np.abs(roots), 1.0)) & (roots.real > 0)
    row, col = np.nonzero(cand)
    U = roots.real[row, col]
    cr = c[row]
    dc = cr[:, 1:] * np.arange(1, deg + 1)
    for _ in range(6):
        d = _polyval(dc, U)
        U = U - np.where(d != 0, _polyval(cr, U) / np.where(d != 0, d, 1.0), 0.0)
    u = U * u_scale
    A2 = np.sqrt(np.maximum(u, 0.0)).astype(complex)
    A1 = (g[row, 0] + g[row, 1] * u) * A2
    N = A2 * _polyval(P[row], u)
    rot = np.where(np.abs(N) > 0, np.abs(N) / np.where(N != 0, N, 1.0), 1.0)   # N e^{i chi} = f0/4 > 0
    A1, A2 = A1 * rot, A2 * rot
    x = np.stack([A1.real, A1.imag, A2.real, A2.imag], axis=-1)
    keep = u > 0
    return row[keep], x[keep]
