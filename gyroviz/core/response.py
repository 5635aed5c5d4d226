"""`frequency_response()`: every steady state of the slow flow vs sigma, with stability and folds.

Two routes, one result:
- "polynomial" (j4 = 0, hence j3 = 1): the real roots of one degree-9 polynomial per sigma
  (`gyroviz.core.polynomial`), exact and complete;
- "continuation" (any j1..j4): pseudo-arclength continuation in sigma
  (`gyroviz.core.continuation`) from seeds found by a multi-start Newton at several sigma,
  so isolas are caught too.
Both routes trace the curves, which give the branch ids, the folds and the plotted lines; the
polynomial roots also seed the continuation and check it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from gyroviz.core import continuation as cont
from gyroviz.core import modulation as mod
from gyroviz.core import polynomial
from gyroviz.core.params import Params
from gyroviz.core.reprs import short_repr
from gyroviz.errors import ParameterError

METHODS = ("auto", "polynomial", "continuation")


@dataclass(frozen=True, eq=False)
class Curve:
    """One continuous solution curve, ordered along its arclength (for plotting).

    `fold` holds the indices of its fold points; `closed` is True for an isola.
    """

    sigma: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    Psi1: np.ndarray
    Psi2: np.ndarray
    stable: np.ndarray
    fold: np.ndarray
    closed: bool

    def __repr__(self) -> str:
        return short_repr(self)

    def segments(self):
        """(start, stop) index pairs of the runs of equal stability, end points shared."""
        edges = np.flatnonzero(np.diff(self.stable.astype(int))) + 1
        bounds = np.concatenate([[0], edges, [len(self.sigma)]])
        return [(int(a), int(min(b + 1, len(self.sigma)))) for a, b in zip(bounds[:-1], bounds[1:])]


@dataclass(frozen=True, eq=False)
class Backbone:
    """Free, undamped steady oscillations (c = f0 = 0): frequency sigma vs amplitudes, per
    linear normal mode `mode` (0, 1); for the Sec. 5 case sigma = -+omega_z/2 - 3/8 alpha a^2."""

    sigma: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    mode: np.ndarray

    def __repr__(self) -> str:
        return short_repr(self)


@dataclass(frozen=True, eq=False)
class Branches:
    """Steady states of the slow flow at the requested sigma.

    Flat arrays, one entry per steady state per sigma (sorted by sigma, then a1):

    Attributes
    ----------
    sigma, a1, a2, Psi1, Psi2 : ndarray
        Detuning, amplitudes and phase lags (phi ~ a1 cos(p tau - Psi1)).
    stable : ndarray of bool
        All eigenvalues of the slow-flow Jacobian have negative real parts.
    growth : ndarray
        The largest real part of those eigenvalues (1/tau).
    branch : ndarray of int
        Id of the fold-to-fold piece of a curve the state lies on: within one id, the states
        are a single-valued function of sigma.
    folds : ndarray, shape (k, 3)
        The fold (jump) points (sigma, a1, a2), located to solver precision.
    hopf : ndarray, shape (k, 3)
        Hopf points (sigma, a1, a2): a complex pair of eigenvalues crosses into the right
        half-plane, the steady state gives way to a slowly modulated (beating) motion.
    backbone : Backbone
    curves : list of Curve
        The traced solution curves, densely sampled, folds included.
    method : str
        "polynomial" or "continuation".
    params : Params
    """

    sigma: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    Psi1: np.ndarray
    Psi2: np.ndarray
    stable: np.ndarray
    growth: np.ndarray
    branch: np.ndarray
    folds: np.ndarray
    hopf: np.ndarray
    backbone: Backbone
    curves: list = field(repr=False)
    method: str = "polynomial"
    params: Params | None = field(default=None, repr=False)

    def __repr__(self) -> str:
        return short_repr(self)

    def __len__(self) -> int:
        return len(self.sigma)

    def count(self) -> tuple[np.ndarray, np.ndarray]:
        """(unique sigma, number of steady states at each)."""
        return np.unique(self.sigma, return_counts=True)

    def multivalued(self) -> tuple[float, float] | None:
        """The sigma interval spanned by all the folds, or None if the response is unique.

        The curves are traced over the whole resonance region, so this holds whatever sigma
        were asked for, also when `folds` (those inside the asked range) is empty.
        """
        s = [c.sigma[i] for c in self.curves for i in c.fold]
        return (float(min(s)), float(max(s))) if s else None

    def records(self) -> list[dict]:
        """One dict per steady state: sigma, a1, a2, psi1, psi2 (the phases Psi), stable."""
        return [{"sigma": float(s), "a1": float(a), "a2": float(b), "psi1": float(p1), "psi2": float(p2),
                 "stable": bool(st)}
                for s, a, b, p1, p2, st in zip(self.sigma, self.a1, self.a2, self.Psi1, self.Psi2, self.stable)]


def stability(x: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Largest real part of the slow-flow Jacobian's eigenvalues at states x (n, 4)."""
    if len(x) == 0:
        return np.empty(0)
    return np.linalg.eigvals(mod.jacobian(x, q)).real.max(axis=-1)


def check_sigma(sigma, unique: bool = True) -> np.ndarray:
    """The detunings sorted ascending (duplicates merged if `unique`); refuses non-finite or <= -1."""
    s = np.atleast_1d(np.asarray(sigma, dtype=float))
    if s.ndim != 1 or len(s) == 0:
        raise ParameterError(f"sigma={sigma!r} is not allowed: one or more finite detunings > -1 are required")
    bad = s[~(np.isfinite(s) & (s > -1))]
    if len(bad):
        raise ParameterError(f"sigma={float(bad[0])!r} is not allowed: a detuning must be finite and > -1 (p = 1 + sigma > 0)")
    return np.unique(s) if unique else np.sort(s)


def _resonance_window(P: cont.Problem) -> tuple[float, float]:
    """Scaled sigma interval outside which the response is a unique, nearly linear state:
    the natural frequencies, widened by 20 line widths and by the largest backbone shift
    3/8 alpha a^2 the energy balance allows (a <= f0 / c)."""
    p = P.params
    centres = -np.array([P.q0[mod.S1], P.q0[mod.S2]]) / P.s_s
    c_min = min([c for c in (p.c1, p.c2) if c > 0], default=0.0)
    a_b = p.f0 / c_min if c_min > 0 else 20 * P.a_s
    lean = min(0.375 * max(abs(p.alpha1), abs(p.alpha2)) * a_b**2 / P.s_s, 200.0)
    return float(centres.min() - lean - 20.0), float(centres.max() + lean + 20.0)


def _multistart(P: cont.Problem, sigmas: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Steady states found by Newton from a grid of starts at each sigma (seeds)."""
    mags = np.array([0.05, 0.4, 1.2, 3.0, 7.0])
    phases = np.linspace(0, 2 * np.pi, 5, endpoint=False)
    m1, m2, p1, p2 = np.meshgrid(mags, mags, phases, phases[::2] + 0.3, indexing="ij")
    A1 = (m1 * np.exp(1j * p1)).ravel() * P.a_s
    A2 = (m2 * np.exp(1j * (p1 + p2))).ravel() * P.a_s
    x0 = np.stack([A1.real, A1.imag, A2.real, A2.imag], axis=-1)
    xs = np.tile(x0, (len(sigmas), 1))
    ss = np.repeat(sigmas, len(x0))
    x, ok = cont.newton(P, xs, ss, iters=60)
    return _dedupe(P, x[ok], ss[ok])


def _dedupe(P: cont.Problem, x, s):
    seeds = []
    for xi, si in zip(x, s):
        if not any(sj == si and np.linalg.norm(xi - xj) < 1e-6 * P.a_s for xj, sj in seeds):
            seeds.append((xi, float(si)))
    return seeds


def _on_traces(P: cont.Problem, traces, x, sigma) -> bool:
    s, y, _ = _grid_points(P, traces, np.array([sigma]))
    return bool(np.any(np.linalg.norm(y - x, axis=-1) < 1e-6 * P.a_s))


def _grid_points(P: cont.Problem, traces, sigmas):
    """States on the traced curves at each sigma (ascending), polished: (sigma, x, branch)."""
    out_s, out_x, out_b = [], [], []
    bid = 0
    s_grid = sigmas / P.s_s
    for tr in traces:
        seg = np.zeros(len(tr.z) - 1, dtype=int)
        for f in tr.folds:
            seg[f:] += 1
        z0, z1 = tr.z[:-1], tr.z[1:]
        lo = np.minimum(z0[:, 4], z1[:, 4])
        hi = np.maximum(z0[:, 4], z1[:, 4])
        # half-open intervals [lo, hi), so a grid sigma on a shared end point counts once;
        # the last grid sigma may sit on an interval's upper end
        i0 = np.searchsorted(s_grid, lo, "left")
        i1 = np.searchsorted(s_grid, hi, "left")
        i1 = np.where((hi == s_grid[-1]) & (lo < hi), len(s_grid), i1)
        n = np.maximum(i1 - i0, 0)
        k = np.repeat(np.arange(len(lo)), n)
        j = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + np.repeat(i0, n)
        if len(k):
            z = cont.hermite_at(z0[k], tr.t[:-1][k], z1[k], tr.t[1:][k], s_grid[j])
            out_s.append(sigmas[j])
            out_x.append(z[:, :4] * P.a_s)
            out_b.append(bid + seg[k])
        bid += int(seg[-1]) + 1 if len(seg) else 1
    if not out_s:
        return np.empty(0), np.empty((0, 4)), np.empty(0, dtype=int)
    s = np.concatenate(out_s)
    x, ok = cont.newton(P, np.concatenate(out_x), s, iters=8)
    return s[ok], x[ok], np.concatenate(out_b)[ok]


def _nearest(P: cont.Problem, s_a, x_a, s_b, x_b):
    """For each state a: distance to the nearest state b at the same sigma, and its index."""
    order = np.argsort(s_b, kind="stable")
    s_b, x_b = s_b[order], x_b[order]
    first = np.searchsorted(s_b, s_a, "left")
    last = np.searchsorted(s_b, s_a, "right")
    width = int((last - first).max(initial=0))
    best = np.full(len(s_a), np.inf)
    idx = np.full(len(s_a), -1)
    for w in range(width):
        c = first + w
        valid = c < last
        cc = np.where(valid, c, 0)
        d = np.where(valid, np.linalg.norm(x_b[cc] - x_a, axis=-1) if len(x_b) else np.inf, np.inf)
        better = d < best
        best = np.where(better, d, best)
        idx = np.where(better, order[cc] if len(order) else -1, idx)
    return best, idx


def _dedupe_points(P: cont.Problem, s, x, b):
    """Drop states that repeat an earlier one at the same sigma (a grid sigma on a fold)."""
    keep = np.ones(len(s), dtype=bool)
    order = np.lexsort((x[:, 0], s))
    s_o, x_o = s[order], x[order]
    for lag in range(1, 4):
        same = (s_o[lag:] == s_o[:-lag]) & (np.linalg.norm(x_o[lag:] - x_o[:-lag], axis=-1) < 1e-7 * P.a_s)
        keep[order[lag:][same]] = False
    return s[keep], x[keep], b[keep]


def _traces(P: cont.Problem, seeds, s_lo, s_hi):
    traces = []
    for x, s in seeds:
        if traces and _on_traces(P, traces, x, s):
            continue
        traces.append(cont.trace(P, x, s, s_lo, s_hi, h_max=max(0.02, min(0.25, (s_hi - s_lo) / 150))))
    return traces


def _curve(P: cont.Problem, tr: cont.Trace) -> Curve:
    x, s = P.unscaled(tr.z)
    a1, a2, Psi1, Psi2 = mod.polar(x)
    st = stability(x, P.q(s)) < 0
    return Curve(s, a1, a2, np.unwrap(Psi1), np.unwrap(Psi2), st, np.array(tr.folds, dtype=int), tr.closed)


def frequency_response(params: Params, sigma, *, method: str = "auto", equations: str = "corrected",
                       refined: bool = False, backbone: bool = True) -> Branches:
    """Every real steady state (a1, a2, Psi1, Psi2) of the slow flow at each sigma.

    Parameters
    ----------
    params : Params
        Parameters (params.sigma is ignored); f0 must be > 0.
    sigma : float or array_like
        Detunings (any order; duplicates are merged).
    method : {"auto", "polynomial", "continuation"}
        "auto" takes the polynomial route where it applies (j4 = 0, omega_z != 0), else
        continuation.
    equations : {"corrected", "paper"}
        Modulation equations (see `gyroviz.core.modulation`).
    refined : bool
        Include the O(omega_z^2) shifts of docs/equations.md §5.
    backbone : bool
        Compute the backbone curve too.

    Returns
    -------
    Branches
    """
    if method not in METHODS:
        raise ParameterError(f"method={method!r} is not allowed; allowed: {', '.join(METHODS)}")
    if not params.f0 > 0:
        raise ParameterError(f"f0={params.f0!r} is not allowed for a frequency response: the drive must be > 0")
    sigmas = check_sigma(sigma)
    P = cont.Problem.make(params, equations, refined)
    use_poly = polynomial.applicable(P.q0)
    if method == "polynomial" and not use_poly:
        raise ParameterError(f"method='polynomial' is not allowed with j4={params.j4!r}, omega_z={params.omega_z!r}: "
                             "it needs j4 = 0 (j3 = 1) and omega_z != 0; use method='continuation'")
    if method == "auto":
        method = "polynomial" if use_poly else "continuation"
    lo, hi = sigmas[0] / P.s_s, sigmas[-1] / P.s_s
    n_lo, n_hi = _resonance_window(P)
    margin = max(0.02 * (hi - lo), 0.05)
    # trace over the whole resonance region, so the ends are unique off-resonance states and
    # every fold and branch near resonance is reached, whatever sigma was asked for
    s_lo, s_hi = min(lo - margin, n_lo), max(hi + margin, n_hi)
    ends = np.array([s_lo, s_hi]) * P.s_s * (1 - 1e-9)
    if method == "polynomial":
        row, xp = polynomial.steady_states(P.q(sigmas), P.a_s**2)
        xp, okp = cont.newton(P, xp, sigmas[row], iters=6)
        row, xp = row[okp], xp[okp]
        re, xe = polynomial.steady_states(P.q(ends), P.a_s**2)
        xe, oke = cont.newton(P, xe, ends[re], iters=6)
        seeds = _dedupe(P, xe[oke], ends[re[oke]])
    else:
        probe = np.unique(np.concatenate([ends, [sigmas[0], sigmas[-1]],
                                          np.linspace(n_lo, n_hi, 10)[1:-1] * P.s_s]))
        seeds = _multistart(P, probe)
    traces = _traces(P, seeds, s_lo, s_hi)
    s, x, b = _grid_points(P, traces, sigmas)
    if method == "polynomial":
        # every root must lie on a traced curve; a root that does not seeds a new one (isola)
        for _ in range(4):
            d, idx = _nearest(P, sigmas[row], xp, s, x)
            missing = np.flatnonzero(d > 1e-6 * P.a_s)
            if len(missing) == 0:
                break
            traces += _traces(P, [(xp[missing[0]], sigmas[row[missing[0]]])], s_lo, s_hi)
            s, x, b = _grid_points(P, traces, sigmas)
        s, x, b = sigmas[row], xp, np.where(d <= 1e-6 * P.a_s, b[idx], -1)
    s, x, b = _dedupe_points(P, s, x, b)
    a1, a2, Psi1, Psi2 = mod.polar(x)
    order = np.lexsort((a1, s))
    s, x, b, a1, a2, Psi1, Psi2 = (v[order] for v in (s, x, b, a1, a2, Psi1, Psi2))
    growth = stability(x, P.q(s))
    curves = [_curve(P, tr) for tr in traces]
    folds = [(c.sigma[i], c.a1[i], c.a2[i]) for c in curves for i in c.fold if lo <= c.sigma[i] / P.s_s <= hi]
    folds = np.array(sorted(folds), dtype=float).reshape(-1, 3)
    hopf = np.array(sorted(h for tr in traces for h in _hopf_points(P, tr) if lo <= h[0] / P.s_s <= hi),
                    dtype=float).reshape(-1, 3)
    bb = backbone_curve(params, max(a1.max(initial=0.0), a2.max(initial=0.0)) * 1.1, equations, refined) \
        if backbone else Backbone(*(np.empty(0),) * 3, np.empty(0, dtype=int))
    return Branches(s, a1, a2, Psi1, Psi2, growth < 0, growth, b, folds, hopf, bb, curves, method, params)


def _hopf_points(P: cont.Problem, tr: cont.Trace) -> list[tuple[float, float, float]]:
    """Where the growth rate changes sign between two points, neither of them a fold."""
    x, s = P.unscaled(tr.z)
    g = stability(x, P.q(s))
    out = []
    folds = set(tr.folds)
    for k in np.flatnonzero(np.sign(g[:-1]) != np.sign(g[1:])):
        if k in folds or k + 1 in folds:
            continue
        z, omega = cont.locate_hopf(P, tr.z[k], tr.t[k], tr.z[k + 1])
        if abs(omega) > 1e-9 * P.s_s:
            xh, sh = P.unscaled(z)
            a1, a2, _, _ = mod.polar(xh)
            out.append((float(sh), float(a1), float(a2)))
    return out


def backbone_curve(params: Params, a_max: float, equations: str = "corrected", refined: bool = False,
                   n: int = 200) -> Backbone:
    """Free undamped steady oscillations from each linear normal mode up to amplitude a_max.

    Unknowns x (4) and sigma with c = f0 = 0. The phase is fixed (x has no component along
    i times the mode's linear shape) and |x| is prescribed; the 6 x 5 system is consistent
    (the gauge symmetry makes one slow-flow equation redundant), so Gauss-Newton converges to
    it quadratically while the amplitude grows.
    """
    q0 = mod.coefficients(params.replace(c1=0.0, c2=0.0, f0=0.0), 0.0, equations=equations, refined=refined)
    # linear part: sigma A = M A with M = -diag(d1, d2) + (i/2) [[0, k2], [k3, 0]]
    M = np.array([[-q0[mod.S1], 0.5j * q0[mod.K2]], [0.5j * q0[mod.K3], -q0[mod.S2]]])
    lam, vec = np.linalg.eig(M)
    parts = []
    for label, mode in enumerate(np.argsort(lam.real)):
        if abs(lam[mode].imag) > 1e-9 * max(abs(lam[mode]), 1e-30):
            continue
        v = vec[:, mode] / np.linalg.norm(vec[:, mode])
        xv = np.array([v[0].real, v[0].imag, v[1].real, v[1].imag])
        radii = np.linspace(0.0, 0.5 * a_max, n)[1:]
        z = _backbone(q0, xv, float(lam[mode].real), radii)
        a1, a2, _, _ = mod.polar(z[:, :4])
        ok = np.all(np.isfinite(z), axis=1)
        parts.append((z[ok, 4], a1[ok], a2[ok], np.full(ok.sum(), label)))
    if not parts:
        return Backbone(np.empty(0), np.empty(0), np.empty(0), np.empty(0, dtype=int))
    return Backbone(*(np.concatenate([p[i] for p in parts]) for i in range(4)))


@njit(cache=True)
def _backbone(q0, xv, sig, radii):
    gauge = np.array([-xv[1], xv[0], -xv[3], xv[2]])
    out = np.full((len(radii), 5), np.nan)
    z = np.empty(5)
    z[:4] = xv * radii[0]
    z[4] = sig
    f = np.empty(4)
    J = np.empty((4, 4))
    A = np.zeros((6, 5))
    res = np.empty(6)
    for k in range(len(radii)):
        r = radii[k]
        nz = math.sqrt(np.sum(z[:4] * z[:4]))
        z[:4] *= r / nz
        for _ in range(30):
            q = q0.copy()
            q[mod.S1] += z[4]
            q[mod.S2] += z[4]
            mod.rhs_jac(z[:4], q, f, J)
            A[:4, :4] = J
            A[0, 4], A[1, 4], A[2, 4], A[3, 4] = z[1], -z[0], z[3], -z[2]
            A[4, :4] = gauge
            A[5, :4] = 2.0 * z[:4] / r
            res[:4] = f
            res[4] = np.sum(gauge * z[:4])
            res[5] = (np.sum(z[:4] * z[:4]) - r * r) / r
            dz = np.linalg.lstsq(A, res)[0]  # rank-deficient where modes are degenerate
            z -= dz
            if math.sqrt(np.sum(dz[:4] ** 2)) < 1e-13 * r and abs(dz[4]) < 1e-16:
                break
        out[k] = z
    return out
