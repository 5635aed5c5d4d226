"""`slow_flow()`: the amplitude and phase envelopes from the modulation equations.

The slow flow (`gyroviz.core.modulation`) changes on the damping and Coriolis time scales,
1/c and 1/omega_z ~ 10^4 tau, so a compiled Dormand-Prince 5(4) with steps of hundreds of tau
and 4th-order dense output integrates a whole transient in about a millisecond.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numba import njit

from gyroviz.core import modulation as mod
from gyroviz.core import rk45_coefficients as rk
from gyroviz.core.checks import is_real
from gyroviz.core.params import Params
from gyroviz.core.rate import RateProfile, rate_at
from gyroviz.core.reprs import short_repr
from gyroviz.core.results import AmplitudePhase
from gyroviz.core.simulate import SolverStats
from gyroviz.core.step_control import accepted_factor, first_step_guess, rejected_factor
from gyroviz.errors import ParameterError, SimulationError

_C, _A, _B, _E, _P = rk.C, rk.A, rk.B, rk.E, rk.P
ERROR_EXPONENT = -1.0 / (rk.ERROR_ESTIMATOR_ORDER + 1)
DEFAULT_SAMPLES = 2001
MAX_STEPS = 10_000_000
OK, TOO_MANY_STEPS, STEP_TOO_SMALL = 0, 1, 2
NO_PROFILE = np.array([-1.0])


@njit(cache=True)
def _field(t, x, q, rate, jj, qt, out):
    """The slow flow at time t; with a profile (rate[0] >= 0) omega_z = omega_z(t) in the
    gyroscopic terms (q[K2], q[K3] then hold j2, j3 alone) and the Euler torque of its
    derivative: A1' += (i j4/4) omega_z' A2, A2' += (i/2) omega_z' A1, with jj = (j4,)."""
    if rate[0] < 0.0:
        mod.rhs(x, q, out)
        return
    wz, dwz = rate_at(t, rate)
    for i in range(mod.NQ):
        qt[i] = q[i]
    qt[mod.K2] = q[mod.K2] * wz
    qt[mod.K3] = q[mod.K3] * wz
    mod.rhs(x, qt, out)
    e1 = 0.25 * jj[0] * dwz
    e2 = 0.5 * dwz
    out[0] -= e1 * x[3]  # i e1 A2 = e1 (-Im A2 + i Re A2)
    out[1] += e1 * x[2]
    out[2] -= e2 * x[1]
    out[3] += e2 * x[0]


@njit(cache=True)
def integrate(q, x0, t_out, rtol, atol, out, stats, rate=NO_PROFILE, jj=NO_PROFILE):
    """RK45 (scipy's coefficients, `gyroviz.core.rk45_coefficients`, and its step control,
    `gyroviz.core.step_control`) from tau = 0 to t_out[-1].

    Fills out[:, k] = x(t_out[k]) by dense output (t_out ascending, >= 0). stats = [steps,
    rejected, nfev]. Returns OK, TOO_MANY_STEPS or STEP_TOO_SMALL. With a packed rate
    profile `rate` (and jj = [j4]), the slow flow of a time-varying omega_z (see `_field`).
    """
    n = 4
    t_end = t_out[-1]
    x = x0.copy()
    K = np.zeros((7, n))
    xs = np.empty(n)
    x_new = np.empty(n)
    qt = np.empty(mod.NQ)
    _field(0.0, x, q, rate, jj, qt, K[0])
    stats[2] += 1
    k = 0
    while k < len(t_out) and t_out[k] <= 0.0:
        out[:, k] = x
        k += 1
    h, _, _ = first_step_guess(x, K[0], rtol, atol)
    h = min(max(h, 1e-3), t_end)
    t = 0.0
    status = OK
    steps = 0
    while k < len(t_out):
        if steps > MAX_STEPS:
            status = TOO_MANY_STEPS
            break
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        rejected = False
        while True:
            if h < min_step or not math.isfinite(h):
                status = STEP_TOO_SMALL
                break
            t_new = min(t + h, t_end)
            hh = t_new - t
            for s in range(1, 6):
                for i in range(n):
                    acc = 0.0
                    for j in range(s):
                        acc += _A[s, j] * K[j, i]
                    xs[i] = x[i] + hh * acc
                _field(t + _C[s] * hh, xs, q, rate, jj, qt, K[s])
            for i in range(n):
                acc = 0.0
                for j in range(6):
                    acc += _B[j] * K[j, i]
                x_new[i] = x[i] + hh * acc
            _field(t + hh, x_new, q, rate, jj, qt, K[6])
            stats[2] += 6
            err = 0.0
            for i in range(n):
                e = 0.0
                for j in range(7):
                    e += _E[j] * K[j, i]
                sc = atol + max(abs(x[i]), abs(x_new[i])) * rtol
                err += (hh * e / sc) ** 2
            err = math.sqrt(err / n)
            if err < 1.0:
                h = hh * accepted_factor(err, ERROR_EXPONENT, rejected)
                break
            h = hh * rejected_factor(err, ERROR_EXPONENT)
            rejected = True
            stats[1] += 1
        if status != OK:
            break
        steps += 1
        stats[0] += 1
        while k < len(t_out) and t_out[k] <= t_new:
            th = (t_out[k] - t) / hh
            for i in range(n):
                v = 0.0
                pw = 1.0
                for r in range(4):
                    pw *= th
                    qr = 0.0
                    for j in range(7):
                        qr += K[j, i] * _P[j, r]
                    v += qr * pw
                out[i, k] = x[i] + hh * v
            k += 1
        t = t_new
        for i in range(n):
            x[i] = x_new[i]
            K[0, i] = K[6, i]
    return status


@dataclass(frozen=True, eq=False)
class Envelope(AmplitudePhase):
    """Amplitude and phase envelopes of phi and theta from the slow flow.

    phi ~ a1 cos(p tau - Psi1) = a1 cos(tau + psi1), theta ~ a2 cos(p tau - Psi2), with the
    phases psi_k = sigma tau - Psi_k of eq. (25), held as `phase1`, `phase2`.

    Attributes
    ----------
    tau : ndarray
        Sample times.
    a1, a2 : ndarray
        Amplitudes of phi and theta (rad).
    Psi1, Psi2 : ndarray
        Phase lags behind the drive (continuous, unwrapped); keys ``phase_lag1``, ``phase_lag2``.
    phase1, phase2 : ndarray
        The phases psi_k = sigma tau - Psi_k of eq. (25) (``psi1``, ``psi2`` before: deprecated
        aliases, easily confused with Psi_k).
    params : Params
    equations : str
        "corrected" (docs/equations.md §5) or "paper" (the printed eqs. 26-27).
    stats : SolverStats

    `records`, `to_dict` and `plot` come from `gyroviz.core.results.AmplitudePhase`.
    """

    COLUMNS: ClassVar[tuple[str, ...]] = ("tau", "a1", "a2", "Psi1", "Psi2", "phase1", "phase2")
    SETTINGS: ClassVar[tuple[str, ...]] = ("equations", "refined")

    tau: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    Psi1: np.ndarray
    Psi2: np.ndarray
    phase1: np.ndarray
    phase2: np.ndarray
    params: Params
    equations: str = "corrected"
    refined: bool = False
    stats: SolverStats | None = field(default=None, repr=False)

    def __repr__(self) -> str:
        return short_repr(self)

    @property
    def psi1(self) -> np.ndarray:
        """Deprecated name of `phase1` (psi_1 = sigma tau - Psi_1)."""
        warnings.warn("Envelope.psi1 is deprecated: use Envelope.phase1 (and Psi1 for the phase lag)",
                      DeprecationWarning, stacklevel=2)
        return self.phase1

    @property
    def psi2(self) -> np.ndarray:
        """Deprecated name of `phase2` (psi_2 = sigma tau - Psi_2)."""
        warnings.warn("Envelope.psi2 is deprecated: use Envelope.phase2 (and Psi2 for the phase lag)",
                      DeprecationWarning, stacklevel=2)
        return self.phase2

    @property
    def A1(self) -> np.ndarray:
        """Complex amplitude (a1/2) e^{-i Psi1} of phi relative to e^{i p tau}."""
        return 0.5 * self.a1 * np.exp(-1j * self.Psi1)

    @property
    def A2(self) -> np.ndarray:
        return 0.5 * self.a2 * np.exp(-1j * self.Psi2)

    @property
    def state(self) -> np.ndarray:
        """Real slow-flow states [Re A1, Im A1, Re A2, Im A2], shape (n, 4)."""
        A1, A2 = self.A1, self.A2
        return np.stack([A1.real, A1.imag, A2.real, A2.imag], axis=-1)

    @property
    def t(self) -> np.ndarray:
        return self.tau / self.params.omega1

    def __len__(self) -> int:
        return len(self.tau)


def _check(tau_end, rtol, atol):
    if not is_real(tau_end) or tau_end <= 0:
        raise ParameterError(f"tau_end={tau_end!r} is not allowed: the end time must be a finite number > 0")
    if not (isinstance(rtol, (int, float)) and 1e-14 <= rtol < 1):
        raise ParameterError(f"rtol={rtol!r} is not allowed: 1e-14 <= rtol < 1")
    if not (isinstance(atol, (int, float)) and 0 < atol < 1):
        raise ParameterError(f"atol={atol!r} is not allowed: 0 < atol < 1")


def integrate_states(q: np.ndarray, x0: np.ndarray, tau: np.ndarray, rtol: float = 1e-9,
                     atol: float = 1e-13, *, rate: np.ndarray | None = None,
                     j4: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Slow-flow states at the ascending times `tau` from x0 at tau = 0; returns (x (n, 4), stats).
    With a packed profile `rate`, q[K2], q[K3] are j2, j3 (see `_field`)."""
    tau = np.ascontiguousarray(tau, dtype=np.float64)
    out = np.empty((4, len(tau)))
    stats = np.zeros(3, dtype=np.int64)
    status = integrate(np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(x0, dtype=np.float64),
                       tau, float(rtol), float(atol), out, stats,
                       NO_PROFILE if rate is None else np.ascontiguousarray(rate, dtype=np.float64),
                       np.array([float(j4)]))
    if status != OK:
        raise SimulationError(f"the slow flow could not be integrated to tau={tau[-1]:.6g} "
                              f"({'too many steps' if status == TOO_MANY_STEPS else 'step size collapsed'}); "
                              "the amplitudes are probably running away (check f0 and alpha)")
    return out.T, stats


def slow_flow(params: Params, tau_end: float | None = None, *, tau=None, rtol: float = 1e-9,
              atol: float = 1e-13, equations: str = "corrected", refined: bool = False,
              rate: RateProfile | None = None) -> Envelope:
    """Integrate the modulation equations from the initial state of eq. (11).

    Parameters
    ----------
    params : Params
        Parameters; the initial state A_k(0) follows from phi0, dphi0, theta0, dtheta0 (see
        `gyroviz.core.modulation.initial_amplitudes`), so a start from rest is A = 0.
    tau_end : float, optional
        End time; the envelope is sampled at 2001 equally spaced times in [0, tau_end].
    tau : array_like, optional
        Sample times instead (ascending, >= 0), e.g. a Run's ``tau``.
    rtol, atol : float
        Tolerances of the adaptive RK45 step control (atol applies to |A|, ~ a/2).
    equations : {"corrected", "paper"}
        The corrected modulation equations (docs/equations.md §5) or the paper's printed (26)-(29).
    refined : bool
        Add the optional O(omega_z^2) frequency shifts of docs/equations.md §5.
    rate : RateProfile, optional
        A slowly varying input rate omega_z(tau) in place of params.omega_z, with the
        Euler-torque terms of its derivative (docs/sensor.md).

    Returns
    -------
    Envelope
    """
    if not isinstance(params, Params):
        raise ParameterError(f"params={params!r} is not allowed: a gyroviz Params is required")
    if tau is None:
        if tau_end is None:
            raise ParameterError("tau_end=None is not allowed without tau: give tau_end or the sample times tau")
        _check(tau_end, rtol, atol)
        tau = np.linspace(0.0, float(tau_end), DEFAULT_SAMPLES)
    else:
        tau = np.asarray(tau, dtype=np.float64)
        if tau.ndim != 1 or len(tau) < 1 or not np.all(np.isfinite(tau)) or tau[0] < 0 \
                or np.any(np.diff(tau) < 0):
            raise ParameterError("tau is not allowed: one-dimensional, finite, ascending sample times >= 0 are required")
        _check(max(float(tau[-1]), 1e-300), rtol, atol)
    if rate is not None and not isinstance(rate, RateProfile):
        raise ParameterError(f"rate={rate!r} is not allowed: a gyroviz RateProfile or None is required")
    if rate is not None and refined:
        raise ParameterError("refined=True is not allowed with a rate profile: its shifts are for a constant omega_z")
    if rate is not None:  # the gyroscopic coefficients per unit rate
        q = mod.coefficients(params.replace(omega_z=1.0), equations=equations)
    else:
        q = mod.coefficients(params, equations=equations, refined=refined)
    A10, A20 = mod.initial_amplitudes(params)
    x0 = np.array([A10.real, A10.imag, A20.real, A20.imag])
    t0 = time.perf_counter()
    x, st = integrate_states(q, x0, tau, rtol, atol, rate=None if rate is None else rate.packed, j4=params.j4)
    elapsed = time.perf_counter() - t0
    a1, a2, Psi1, Psi2 = mod.polar(x)
    Psi1, Psi2 = np.unwrap(Psi1), np.unwrap(Psi2)
    sig = params.sigma
    return Envelope(tau, a1, a2, Psi1, Psi2, sig * tau - Psi1, sig * tau - Psi2, params, equations, refined,
                    SolverStats(int(st[0]), int(st[1]), int(st[2]), elapsed, float(rtol), float(atol)))


def settle(q: np.ndarray, x0: np.ndarray, tau_settle: float, rtol: float = 1e-9,
           atol: float = 1e-13) -> np.ndarray:
    """The slow-flow state after `tau_settle` from x0 (for quasi-static sweeps)."""
    x, _ = integrate_states(q, x0, np.array([float(tau_settle)]), rtol, atol)
    return x[-1]
