"""First-harmonic analysis of sampled motion: envelopes, steady amplitudes, settling.

Convention (eq. (25) in docs/equations.md): phi ~ a1 cos(p tau - Psi1), theta ~ a2 cos(p tau - Psi2),
so the complex amplitude (1/N) sum x e^{-i p tau} = (a/2) e^{-i Psi}.

Settled or not: the fit over the last drive periods is a steady state only if the per-period
envelope has stayed within `tolerance` of the fitted amplitude throughout the last quarter of
the run (`SETTLED_FRACTION`). A window of a few hundred periods alone cannot tell: the slow
flow moves on the damping time 2/c and the beat period 2 pi/omega_z, tens of thousands of
tau, so a run stopped on an overshoot looks flat over its last periods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gyroviz.core.checks import is_whole
from gyroviz.core.periods import whole_periods
from gyroviz.core.reprs import short_repr
from gyroviz.core.results import AmplitudePhase
from gyroviz.errors import ParameterError

#: the trailing fraction of a run over which the envelope must stay within tolerance
SETTLED_FRACTION = 0.25


@dataclass(frozen=True)
class HarmonicEnvelope(AmplitudePhase):
    """First-harmonic amplitude and phase of phi and theta, one value per drive period.

    `tau` is the middle of each period window; `a1`, `Psi1` belong to phi, `a2`, `Psi2` to theta.
    `records`, `to_dict` and `plot` come from `gyroviz.core.results.AmplitudePhase`.
    """

    COLUMNS: ClassVar[tuple[str, ...]] = ("tau", "a1", "a2", "Psi1", "Psi2")

    tau: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    Psi1: np.ndarray
    Psi2: np.ndarray

    def __repr__(self) -> str:
        return short_repr(self)


@dataclass(frozen=True)
class SteadyState:
    """Steady first-harmonic response of a run.

    Attributes
    ----------
    a1, a2 : float
        Amplitudes of phi and theta, least-squares fit at the drive frequency p over the last
        `periods` drive periods.
    Psi1, Psi2 : float
        Phase lags in (-pi, pi]: phi ~ a1 cos(p tau - Psi1) (Psi of eq. 25).
    settled_phi, settled_theta : bool
        Whether the per-period amplitude of phi (theta) stays within `tolerance` of a1 (a2)
        throughout the last quarter of the run; if not, a1 (a2) is a fit to a transient.
    drift_phi, drift_theta : float
        Largest relative deviation |a(tau)/a1 - 1| of the per-period amplitude over the last
        quarter of the run (the figure `settled_*` compares with `tolerance`).
    settle_tau_phi, settle_tau_theta : float
        tau after which the per-period amplitude stays within `tolerance` of a1 (a2);
        nan unless settled.
    peak_a1, peak_a2 : float
        Largest per-period amplitude over the run, and the tau where it occurs
        (`peak_tau_phi`, `peak_tau_theta`).
    periods : int
        Number of drive periods used in the fit (exactly ``periods * samples_per_period``
        samples, so harmonics of p leak nothing into the fit).
    tolerance : float
        Relative band of the settling decision.
    """

    a1: float
    a2: float
    Psi1: float
    Psi2: float
    settle_tau_phi: float
    settle_tau_theta: float
    peak_a1: float
    peak_a2: float
    peak_tau_phi: float
    peak_tau_theta: float
    periods: int
    tolerance: float
    settled_phi: bool = False
    settled_theta: bool = False
    drift_phi: float = math.nan
    drift_theta: float = math.nan

    @property
    def settled(self) -> bool:
        """Both modes settled."""
        return self.settled_phi and self.settled_theta

    def to_dict(self) -> dict[str, float | bool | None]:
        """The fields, with nan (not settled, not measured) as None for JSON."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in self.__dict__.items()}


def fit_harmonic(tau: np.ndarray, x: np.ndarray, p: float) -> tuple[float, float]:
    """Least-squares fit x ~ a cos(p tau - Psi) + c; returns (a, Psi)."""
    M = np.column_stack([np.cos(p * tau), np.sin(p * tau), np.ones_like(tau)])
    (ca, sa, _), *_ = np.linalg.lstsq(M, x, rcond=None)
    return float(math.hypot(ca, sa)), float(math.atan2(sa, ca))


def harmonic_envelope(tau: np.ndarray, phi: np.ndarray, theta: np.ndarray, p: float,
                      samples_per_period: int) -> HarmonicEnvelope:
    """Per-period first-harmonic amplitudes of phi and theta on a grid of `samples_per_period`
    samples per drive period (the grid of `simulate`), one value per whole period."""
    n = samples_per_period
    m = whole_periods(len(tau), n)
    if m < 1:
        empty = np.empty(0)
        return HarmonicEnvelope(empty, empty, empty, empty, empty)
    # exactly one period per block, so the bin-1 projection is an exact harmonic fit
    from gyroviz.core import period_projection  # numba: not on `import gyroviz`

    tau, phi, theta = (np.ascontiguousarray(x, dtype=np.float64) for x in (tau, phi, theta))
    c, s = period_projection.phase_table(tau, float(p), int(n))
    out = np.empty((4, m))
    period_projection.project(tau, phi, theta, float(p), c, s, int(m), out)
    mid = np.asarray(tau)[: m * n: n] + 0.5 * (2.0 * math.pi / p)
    return HarmonicEnvelope(mid, out[0], out[1], out[2], out[3])


def settle_tau(tau: np.ndarray, a: np.ndarray, final: float, tolerance: float) -> float:
    """tau after which `a` stays within `tolerance` (relative) of `final`; nan if it never does."""
    if len(a) == 0:
        return math.nan
    outside = np.flatnonzero(np.abs(a - final) > tolerance * abs(final))
    if len(outside) == 0:
        return float(tau[0])
    last = outside[-1]
    return math.nan if last == len(a) - 1 else float(tau[last + 1])


def drift(tau: np.ndarray, a: np.ndarray, final: float, fraction: float = SETTLED_FRACTION) -> float:
    """Largest |a/final - 1| over the last `fraction` of the span of `tau` (nan if empty)."""
    if len(a) == 0 or final == 0 or not math.isfinite(final):
        return math.nan
    tail = tau >= tau[-1] - fraction * (tau[-1] - tau[0])
    return float(np.max(np.abs(a[tail] / final - 1.0)))


def steady_state(tau: np.ndarray, phi: np.ndarray, theta: np.ndarray, p: float, samples_per_period: int, periods: int = 200,
                 tolerance: float = 0.01, envelope: HarmonicEnvelope | None = None) -> SteadyState:
    """First-harmonic fit over the last `periods` drive periods, and whether it is steady.

    Parameters
    ----------
    tau, phi, theta : ndarray
        Samples on the grid of `simulate`: `samples_per_period` per drive period 2 pi/p.
    p : float
        Drive frequency (nondimensional).
    samples_per_period : int
        Samples per drive period of the grid.
    periods : int
        Drive periods of the fit (the last ones).
    tolerance : float
        Relative band of the settling decision (see `SteadyState`).
    envelope : HarmonicEnvelope, optional
        ``harmonic_envelope(tau, phi, theta, p, samples_per_period)`` if the caller has it
        already (it is the bulk of the work).

    Returns
    -------
    SteadyState
    """
    period = 2.0 * math.pi / p
    if not is_whole(periods) or periods < 1:
        raise ParameterError(f"periods={periods!r} is not allowed: a whole number of drive periods >= 1")
    if tau[-1] - tau[0] < periods * period * (1 - 1e-9):
        raise ParameterError(
            f"periods={periods} is not allowed: the run spans only {(tau[-1] - tau[0]) / period:.1f} "
            "drive periods; use fewer periods or a longer run")
    # exactly periods * samples_per_period samples: a whole number of periods of the grid, on
    # which the constant and every harmonic of p are orthogonal to cos p tau and sin p tau
    sel = slice(max(len(tau) - periods * samples_per_period, 0), None)
    env = harmonic_envelope(tau, phi, theta, p, samples_per_period) if envelope is None else envelope
    return state_from(tau[sel], phi[sel], theta[sel], p, env, periods, tolerance)


def state_from(tau: np.ndarray, phi: np.ndarray, theta: np.ndarray, p: float, env: HarmonicEnvelope,
               periods: int, tolerance: float) -> SteadyState:
    """The `SteadyState` of a fit over the samples `tau`, `phi`, `theta` (the last `periods`
    whole drive periods of a run) and the run's whole harmonic envelope `env`: what
    `steady_state` and a streamed run's `SteadyStream` both compute."""
    a1, Psi1 = fit_harmonic(tau, phi, p)
    a2, Psi2 = fit_harmonic(tau, theta, p)
    i1 = int(np.argmax(env.a1)) if len(env.a1) else 0
    i2 = int(np.argmax(env.a2)) if len(env.a2) else 0
    d1, d2 = drift(env.tau, env.a1, a1), drift(env.tau, env.a2, a2)
    ok1, ok2 = bool(d1 <= tolerance), bool(d2 <= tolerance)
    return SteadyState(
        a1=a1, a2=a2, Psi1=Psi1, Psi2=Psi2,
        settle_tau_phi=settle_tau(env.tau, env.a1, a1, tolerance) if ok1 else math.nan,
        settle_tau_theta=settle_tau(env.tau, env.a2, a2, tolerance) if ok2 else math.nan,
        peak_a1=float(env.a1[i1]) if len(env.a1) else math.nan,
        peak_a2=float(env.a2[i2]) if len(env.a2) else math.nan,
        peak_tau_phi=float(env.tau[i1]) if len(env.tau) else math.nan,
        peak_tau_theta=float(env.tau[i2]) if len(env.tau) else math.nan,
        periods=periods, tolerance=tolerance,
        settled_phi=ok1, settled_theta=ok2, drift_phi=d1, drift_theta=d2,
    )
