"""Pseudo-arclength continuation of slow-flow steady states in sigma, and fold location.

Everything works in scaled variables z = (x / a_s, sigma / s_s), in which the steady-state
curves have extents of order one, so one step-length control fits every parameter set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from gyroviz.core import modulation as mod
from gyroviz.core.params import Params


@njit(cache=True)
def _gdg(z, q0, a_s, s_s, G, DG):
    q = q0.copy()
    q[mod.S1] += s_s * z[4]
    q[mod.S2] += s_s * z[4]
    x = a_s * z[:4]
    f = np.empty(4)
    J = np.empty((4, 4))
    mod.rhs_jac(x, q, f, J)
    for i in range(4):
        G[i] = f[i] / (s_s * a_s)
        for j in range(4):
            DG[i, j] = J[i, j] / s_s
    # d(field)/d(sigma) = -i A_k
    DG[0, 4] = z[1]
    DG[1, 4] = -z[0]
    DG[2, 4] = z[3]
    DG[3, 4] = -z[2]


@njit(cache=True)
def _correct(zp, t, q0, a_s, s_s, tol, max_iter):
    """Newton on [G(z) = 0, t.(z - zp) = 0] from zp; returns (z, iterations, converged)."""
    z = zp.copy()
    G = np.empty(4)
    DG = np.empty((4, 5))
    M = np.empty((5, 5))
    r = np.empty(5)
    for it in range(max_iter):
        _gdg(z, q0, a_s, s_s, G, DG)
        M[:4, :] = DG
        M[4, :] = t
        r[:4] = G
        r[4] = 0.0
        for i in range(5):
            r[4] += t[i] * (z[i] - zp[i])
        dz = np.linalg.solve(M, r)
        z -= dz
        if not np.all(np.isfinite(z)):
            return z, it + 1, False
        if math.sqrt(np.sum(dz * dz)) < tol * (1.0 + math.sqrt(np.sum(z * z))):
            return z, it + 1, True
    return z, max_iter, False


@njit(cache=True)
def _tangent(z, t_ref, q0, a_s, s_s):
    G = np.empty(4)
    DG = np.empty((4, 5))
    _gdg(z, q0, a_s, s_s, G, DG)
    M = np.empty((5, 5))
    M[:4, :] = DG
    M[4, :] = t_ref
    e = np.zeros(5)
    e[4] = 1.0
    t = np.linalg.solve(M, e)
    return t / math.sqrt(np.sum(t * t))


@dataclass
class Problem:
    """The steady-state problem F(x, sigma) = 0 of given parameters, with its scales."""

    params: Params
    q0: np.ndarray      # coefficients at sigma = 0
    a_s: float          # amplitude scale of x (|A|)
    s_s: float          # sigma scale

    @classmethod
    def make(cls, params: Params, equations: str = "corrected", refined: bool = False) -> Problem:
        q0 = mod.coefficients(params, 0.0, equations=equations, refined=refined)
        a_s = mod.amplitude_scale(params)
        alpha = max(abs(params.alpha1), abs(params.alpha2))
        s_s = max(params.c1, params.c2, abs(q0[mod.K2]), abs(q0[mod.K3]), 6 * alpha * a_s**2, 1e-12)
        return cls(params, q0, a_s, s_s)

    def q(self, sigma) -> np.ndarray:
        """Coefficients at sigma: (12,) for a scalar, (n, 12) for an array."""
        sigma = np.asarray(sigma, dtype=float)
        q = np.broadcast_to(self.q0, (*sigma.shape, mod.NQ)).copy()
        q[..., mod.S1] += sigma
        q[..., mod.S2] += sigma
        return q

    def scaled(self, x, sigma) -> np.ndarray:
        return np.concatenate([np.asarray(x) / self.a_s, [sigma / self.s_s]])

    def unscaled(self, z) -> tuple[np.ndarray, np.ndarray | float]:
        """(state x, detuning sigma) of the scaled continuation variable z (one point or many)."""
        return z[..., :4] * self.a_s, z[..., 4] * self.s_s


def newton(problem: Problem, x, sigma, iters: int = 40, max_step: float = 0.5):
    """Damped Newton at fixed sigma for many states at once: x (n, 4), sigma (n,).

    Returns (x, converged). The step is limited to `max_step` times |x| + a_s, so starts far
    from any root wander instead of jumping to infinity; each row stops on its own.
    """
    x = np.array(x, dtype=float, copy=True).reshape(-1, 4)
    sigma = np.broadcast_to(np.asarray(sigma, dtype=float), (len(x),)).copy()
    ok = np.zeros(len(x), dtype=np.bool_)
    scale_f = 0.25 * problem.params.f0 + problem.s_s * problem.a_s * 1e-6
    _newton_rows(x, sigma, problem.q0, problem.a_s, scale_f, iters, max_step, ok)
    return x, ok


@njit(cache=True)
def _solve4(J, b, out):
    """Gaussian elimination with partial pivoting; False if J is singular."""
    M = J.copy()
    r = b.copy()
    for c in range(4):
        p = c
        for i in range(c + 1, 4):
            if abs(M[i, c]) > abs(M[p, c]):
                p = i
        if M[p, c] == 0.0 or not math.isfinite(M[p, c]):
            return False
        if p != c:
            for k in range(4):
                M[c, k], M[p, k] = M[p, k], M[c, k]
            r[c], r[p] = r[p], r[c]
        for i in range(c + 1, 4):
            m = M[i, c] / M[c, c]
            for k in range(c, 4):
                M[i, k] -= m * M[c, k]
            r[i] -= m * r[c]
    for c in range(3, -1, -1):
        acc = r[c]
        for k in range(c + 1, 4):
            acc -= M[c, k] * out[k]
        out[c] = acc / M[c, c]
    return True


@njit(cache=True)
def _newton_rows(x, sigma, q0, a_s, scale_f, iters, max_step, ok):
    f = np.empty(4)
    J = np.empty((4, 4))
    dx = np.empty(4)
    for r in range(x.shape[0]):
        q = q0.copy()
        q[mod.S1] += sigma[r]
        q[mod.S2] += sigma[r]
        xr = x[r]
        done = False
        for _ in range(iters):
            mod.rhs_jac(xr, q, f, J)
            if not _solve4(J, f, dx):
                break
            nx = math.sqrt(np.sum(xr * xr))
            nd = math.sqrt(np.sum(dx * dx))
            lim = max_step * (nx + a_s)
            fac = 1.0 if nd <= lim else lim / nd
            for i in range(4):
                xr[i] -= fac * dx[i]
            if nd < 1e-11 * (nx + a_s) and math.sqrt(np.sum(f * f)) < 1e-8 * scale_f:
                done = True
                break
            if nx > 1e4 * a_s or not math.isfinite(nx):
                break
        mod.rhs(xr, q, f)
        ok[r] = done or math.sqrt(np.sum(f * f)) < 1e-9 * scale_f


@dataclass
class Trace:
    """A traced curve in scaled variables: points z (n, 5), unit tangents t (n, 5), whether it
    closed on itself, and the indices of the fold points inserted into it."""

    z: np.ndarray
    t: np.ndarray
    closed: bool
    folds: list


def trace(problem: Problem, x0, sigma0: float, s_lo: float, s_hi: float, *, h_max: float = 0.1,
          max_steps: int = 20000) -> Trace:
    """The whole curve through the steady state (x0, sigma0), both ways, until it leaves
    [s_lo, s_hi] (scaled sigma, margins included by the caller) or closes into an isola."""
    P = problem
    z0 = P.scaled(x0, sigma0)
    e = np.zeros(5)
    e[4] = 1.0
    t0 = _tangent(z0, e, P.q0, P.a_s, P.s_s)
    fwd_z, fwd_t, closed = _march(P, z0, t0, s_lo, s_hi, h_max, max_steps)
    if closed:
        zs, ts = fwd_z, fwd_t
    else:
        bwd_z, bwd_t, _ = _march(P, z0, -t0, s_lo, s_hi, h_max, max_steps)
        zs = bwd_z[::-1] + fwd_z[1:]
        ts = [-t for t in bwd_t[::-1]] + fwd_t[1:]
    z, t, folds = _insert_folds(P, np.array(zs), np.array(ts))
    return Trace(z, t, closed, folds)


def _march(P: Problem, z0, t0, s_lo, s_hi, h_max, max_steps):
    z, t = z0.copy(), t0.copy()
    zs, ts = [z.copy()], [t.copy()]
    h = 0.25 * h_max
    h_min = 1e-9 * h_max
    travelled = 0.0
    for _ in range(max_steps):
        zc, iters, ok = _correct(z + h * t, t, P.q0, P.a_s, P.s_s, 1e-12, 12)
        if ok:
            tn = _tangent(zc, t, P.q0, P.a_s, P.s_s)
            chord = np.linalg.norm(zc - z)
            # refuse steps that turn sharply or skip along: they may have jumped curves
            ok = float(tn @ t) > 0.97 and chord < 2.0 * h
        if not ok:
            h *= 0.5
            if h < h_min:
                break
            continue
        travelled += float(np.linalg.norm(zc - z))
        z, t = zc, tn
        zs.append(z.copy())
        ts.append(t.copy())
        if z[4] < s_lo or z[4] > s_hi:
            return zs, ts, False
        if travelled > 4 * h and np.linalg.norm(z - z0) < 1.5 * h and float(t @ t0) > 0.9:
            zs[-1], ts[-1] = z0.copy(), t0.copy()
            return zs, ts, True
        h = min(h_max, h * 1.5) if iters <= 3 else (h * 0.7 if iters >= 6 else h)
    return zs, ts, False


def _insert_folds(P: Problem, z, t):
    """Locate the folds (t_sigma = 0) between consecutive points and insert them."""
    out_z, out_t, folds = [z[0]], [t[0]], []
    for k in range(len(z) - 1):
        if t[k, 4] * t[k + 1, 4] < 0:
            zf, tf = _locate_fold(P, z[k], t[k], z[k + 1])
            if zf is not None:
                out_z.append(zf)
                out_t.append(tf)
                folds.append(len(out_z) - 1)
        out_z.append(z[k + 1])
        out_t.append(t[k + 1])
    return np.array(out_z), np.array(out_t), folds


def _locate_fold(P: Problem, z0, t0, z1):
    """Illinois iteration on the arclength step theta with t_sigma(z(theta)) = 0."""
    def point(theta):
        zc, _, ok = _correct(z0 + theta * t0, t0, P.q0, P.a_s, P.s_s, 1e-13, 20)
        tc = _tangent(zc, t0, P.q0, P.a_s, P.s_s)
        return zc, tc, ok

    a, b = 0.0, float(t0 @ (z1 - z0))
    fa = t0[4]
    zb, tb, _ = point(b)
    fb = tb[4]
    if fa * fb > 0:
        return None, None
    side = 0
    zc, tc = zb, tb
    for _ in range(60):
        c = b - fb * (b - a) / (fb - fa)
        zc, tc, ok = point(c)
        fc = tc[4]
        if not ok:
            return None, None
        if abs(fc) < 1e-13 or abs(b - a) < 1e-14:
            break
        if fc * fb < 0:
            a, fa = b, fb
            side = 0
        else:
            fa = fa * 0.5 if side == -1 else fa
            side = -1
        b, fb = c, fc
    return zc, tc


def hermite_at(z0, t0, z1, t1, s_target):
    """Points on the cubic Hermite arcs between z0 and z1 (rows) where sigma = s_target.

    Each arc must be monotone in sigma (folds inserted), so bisection on theta finds the point.
    """
    L = np.linalg.norm(z1 - z0, axis=-1)[:, None]
    m0, m1 = L * t0, L * t1

    def H(th):
        th = th[:, None]
        h00 = 2 * th**3 - 3 * th**2 + 1
        h10 = th**3 - 2 * th**2 + th
        h01 = -2 * th**3 + 3 * th**2
        h11 = th**3 - th**2
        return h00 * z0 + h10 * m0 + h01 * z1 + h11 * m1

    lo = np.zeros(len(z0))
    hi = np.ones(len(z0))
    up = z1[:, 4] >= z0[:, 4]
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        below = H(mid)[:, 4] < s_target
        go_right = below == up
        lo = np.where(go_right, mid, lo)
        hi = np.where(go_right, hi, mid)
    return H(0.5 * (lo + hi))


def growth_rate(P: Problem, z) -> tuple[float, float]:
    """(largest real part, its imaginary part) of the Jacobian's eigenvalues at scaled z."""
    x, s = P.unscaled(np.asarray(z))
    lam = np.linalg.eigvals(mod.jacobian(x, P.q(s)))
    i = int(np.argmax(lam.real))
    return float(lam[i].real), float(lam[i].imag)


def locate_hopf(P: Problem, z0, t0, z1):
    """Bisection along the arc from z0 towards z1 for the change of sign of the growth rate.

    Returns (z, omega): the point and the imaginary part of the critical eigenvalue (nonzero
    at a Hopf bifurcation, where a slow modulation of the amplitudes is born)."""
    g0, _ = growth_rate(P, z0)
    a, b = 0.0, float(t0 @ (z1 - z0))
    zc = z1
    for _ in range(50):
        c = 0.5 * (a + b)
        zc, _, ok = _correct(z0 + c * t0, t0, P.q0, P.a_s, P.s_s, 1e-13, 20)
        if not ok:
            break
        gc, _ = growth_rate(P, zc)
        if gc * g0 > 0:
            a = c
        else:
            b = c
    return zc, growth_rate(P, zc)[1]
