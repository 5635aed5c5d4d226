"""`compare`: two recorded runs on a common grid — differences, parameter diff, summary figures.

Common grid
-----------
Runs with the same sample spacing are compared sample by sample over the samples both
have (no interpolation). Otherwise the common grid is that of the coarser run over the
time span both cover, and the finer run is evaluated on it by cubic Hermite interpolation
of phi (theta) from its samples and its recorded derivatives dphi (dtheta): fourth-order
accurate, a relative error of about (h p)^4 / 384, 4e-6 at 32 samples per period. Rates
are interpolated linearly (their derivatives are not recorded).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gyroviz.core.params import PARAM_NAMES
from gyroviz.errors import RecordingError


@dataclass(frozen=True)
class Comparison:
    """Result of `compare`.

    Attributes
    ----------
    tau : ndarray
        Common grid.
    phi_a, phi_b, theta_a, theta_b, dphi_a, dphi_b, dtheta_a, dtheta_b : ndarray
        Both runs on the common grid.
    interpolated : str
        "" if no run was interpolated, else which one ("A" or "B").
    param_diff : list of (name, value_a, value_b)
        Parameters, model and solver settings that differ (exact float comparison).
    max_dphi, max_dtheta : float
        max |phi_b - phi_a|, max |theta_b - theta_a| on the grid.
    d_a1, d_a2 : float
        Steady amplitude differences a_B - a_A (nan if a run is too short for a fit).
    d_settle_phi, d_settle_theta : float
        Settling-time differences in tau, B - A (nan if either has not settled).
    steady_a, steady_b : SteadyState or None
    """

    tau: np.ndarray
    phi_a: np.ndarray
    phi_b: np.ndarray
    theta_a: np.ndarray
    theta_b: np.ndarray
    dphi_a: np.ndarray
    dphi_b: np.ndarray
    dtheta_a: np.ndarray
    dtheta_b: np.ndarray
    interpolated: str
    param_diff: list
    max_dphi: float
    max_dtheta: float
    d_a1: float
    d_a2: float
    d_settle_phi: float
    d_settle_theta: float
    omega1: float
    steady_a: object = field(default=None, repr=False)
    steady_b: object = field(default=None, repr=False)

    @property
    def delta_phi(self) -> np.ndarray:
        return self.phi_b - self.phi_a

    @property
    def delta_theta(self) -> np.ndarray:
        return self.theta_b - self.theta_a

    @property
    def identical(self) -> bool:
        """No parameter differs and the runs agree exactly on the grid."""
        return not self.param_diff and self.max_dphi == 0 and self.max_dtheta == 0

    def summary(self) -> dict:
        """The figures of ``gyroviz compare --json``."""
        def s(ss, key):
            return getattr(ss, key) if ss is not None else math.nan

        return {
            "max_abs_dphi": self.max_dphi, "max_abs_dtheta": self.max_dtheta,
            "d_a1": self.d_a1, "d_a2": self.d_a2,
            "d_settle_tau_phi": self.d_settle_phi, "d_settle_tau_theta": self.d_settle_theta,
            "d_settle_s_phi": self.d_settle_phi / self.omega1,
            "d_settle_s_theta": self.d_settle_theta / self.omega1,
            "a": {"a1": s(self.steady_a, "a1"), "a2": s(self.steady_a, "a2"),
                  "settle_tau_phi": s(self.steady_a, "settle_tau_phi"),
                  "settle_tau_theta": s(self.steady_a, "settle_tau_theta")},
            "b": {"a1": s(self.steady_b, "a1"), "a2": s(self.steady_b, "a2"),
                  "settle_tau_phi": s(self.steady_b, "settle_tau_phi"),
                  "settle_tau_theta": s(self.steady_b, "settle_tau_theta")},
            "grid": {"samples": len(self.tau), "tau_start": float(self.tau[0]) if len(self.tau) else math.nan,
                     "tau_end": float(self.tau[-1]) if len(self.tau) else math.nan,
                     "interpolated": self.interpolated or None},
            "params_differ": [{"name": n, "a": a, "b": b} for n, a, b in self.param_diff],
        }


def parameter_diff(a, b) -> list:
    """(name, value_a, value_b) of every parameter, the model and solver setting that differ."""
    out = [(k, getattr(a.params, k), getattr(b.params, k)) for k in PARAM_NAMES
           if getattr(a.params, k) != getattr(b.params, k)]
    if a.run.model != b.run.model:
        out.append(("model", a.run.model, b.run.model))
    if a.run.samples_per_period != b.run.samples_per_period:
        out.append(("samples_per_period", a.run.samples_per_period, b.run.samples_per_period))
    for k in ("rtol", "atol"):
        va, vb = getattr(a.run.stats, k), getattr(b.run.stats, k)
        if va != vb and not (math.isnan(va) and math.isnan(vb)):
            out.append((k, va, vb))
    return out


def compare(a, b) -> Comparison:
    """Compare two recordings (`Recording` objects, or anything with ``.run`` and ``.params``).

    See the module docstring for the common grid.
    """
    ra, rb = a.run, b.run
    if len(ra) < 2 or len(rb) < 2:
        raise RecordingError("compare needs runs of at least 2 samples each")
    ha, hb = ra.tau[1] - ra.tau[0], rb.tau[1] - rb.tau[0]
    if ha == hb and ra.tau[0] == rb.tau[0]:
        n = min(len(ra), len(rb))
        tau = ra.tau[:n]
        cols_a = [getattr(ra, k)[:n] for k in ("phi", "theta", "dphi", "dtheta")]
        cols_b = [getattr(rb, k)[:n] for k in ("phi", "theta", "dphi", "dtheta")]
        which = ""
    else:
        lo, hi = max(ra.tau[0], rb.tau[0]), min(ra.tau[-1], rb.tau[-1])
        if hi <= lo:
            raise RecordingError("the two runs do not overlap in time; there is nothing to compare")
        coarse, fine, which = (ra, rb, "B") if ha >= hb else (rb, ra, "A")
        sel = (coarse.tau >= lo) & (coarse.tau <= hi)
        tau = coarse.tau[sel]
        on_coarse = [getattr(coarse, k)[sel] for k in ("phi", "theta", "dphi", "dtheta")]
        on_fine = _hermite(fine, tau)
        cols_a, cols_b = (on_coarse, on_fine) if which == "B" else (on_fine, on_coarse)
    ssa, ssb = ra.end_state(), rb.end_state()

    def d(key):
        if ssa is None or ssb is None:
            return math.nan
        return getattr(ssb, key) - getattr(ssa, key)

    return Comparison(
        tau, cols_a[0], cols_b[0], cols_a[1], cols_b[1], cols_a[2], cols_b[2], cols_a[3], cols_b[3], which,
        parameter_diff(a, b),
        float(np.max(np.abs(cols_b[0] - cols_a[0]))), float(np.max(np.abs(cols_b[1] - cols_a[1]))),
        d("a1"), d("a2"), d("settle_tau_phi"), d("settle_tau_theta"), a.params.omega1, ssa, ssb)


def _hermite(run, tau: np.ndarray) -> list[np.ndarray]:
    from scipy.interpolate import CubicHermiteSpline

    phi = CubicHermiteSpline(run.tau, run.phi, run.dphi)(tau)
    theta = CubicHermiteSpline(run.tau, run.theta, run.dtheta)(tau)
    return [phi, theta, np.interp(tau, run.tau, run.dphi), np.interp(tau, run.tau, run.dtheta)]


