"""Comparison of two or more runs: envelope, steady-state, settling and parameter differences.

Every run is compared with the first one (the reference).

Envelopes
---------
Each run's amplitude envelopes a1(tau), a2(tau) (its slow flow when given, else its own
per-period first-harmonic fit) are put on one common grid, one point per drive period of the
slowest drive over the span all runs cover, by linear interpolation, and differenced there.
An envelope difference means something for any two runs, whatever their drive frequencies.

Pointwise differences
---------------------
A pointwise difference phi_B(tau) - phi_A(tau) is only meaningful when both runs are driven at
the same frequency p = 1 + sigma and share omega1: otherwise their phases drift apart and the
difference swings between |a1_A - a1_B| and a1_A + a1_B, whatever the physics. Where the drive
frequencies agree, B is first shifted in time by the phase offset dPsi1 / p that best aligns
its drive motion with A's (the amplitude-weighted mean phase difference of the first
harmonics over the last 200 periods, where a settled run's phase no longer moves), so what
remains is the difference of the motions, not of their phases: at the end of two settled runs,
about the difference of their steady amplitudes.

Common sample grid
------------------
Runs with the same sample spacing are compared sample by sample (no interpolation). Otherwise
the grid is that of the coarser run over the span both cover, and the finer run is evaluated
on it by cubic Hermite interpolation of phi (theta) from its samples and its derivatives dphi
(dtheta): fourth-order accurate, a relative error of about (h p)^4 / 384, 4e-6 at 32 samples
per period.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gyroviz.core.params import PARAM_NAMES
from gyroviz.errors import ParameterError

END_PERIODS = 200  # the window of the end figures, as the steady-state fit's


@dataclass(frozen=True)
class RunEnvelope:
    """Amplitude envelopes of one run on the common envelope grid.

    Attributes
    ----------
    a1, a2 : ndarray
        Amplitudes of phi and theta (rad) on `Comparison.envelope_tau`.
    source : str
        "slow flow" or "harmonic fit" (the run's own per-period first harmonic).
    """

    a1: np.ndarray
    a2: np.ndarray
    source: str


@dataclass(frozen=True)
class Pointwise:
    """Phase-aligned pointwise differences of one run against the reference.

    Attributes
    ----------
    tau : ndarray
        Grid (the reference run's time).
    delta_phi, delta_theta : ndarray
        phi_B(tau + shift_tau) - phi_A(tau), the same for theta.
    shift_Psi1 : float
        Phase offset dPsi1 = Psi1_B - Psi1_A removed (rad, in (-pi, pi]).
    shift_tau : float
        The time shift dPsi1 / p applied to B.
    raw_tau, raw_delta_phi, raw_delta_theta : ndarray
        phi_B - phi_A, theta_B - theta_A without the alignment, on the common sample grid.
    interpolated : bool
        Whether B (or A) was interpolated (cubic Hermite) onto the grid.
    period : float
        The drive period 2 pi / p.
    """

    tau: np.ndarray
    delta_phi: np.ndarray
    delta_theta: np.ndarray
    shift_Psi1: float
    shift_tau: float
    raw_tau: np.ndarray
    raw_delta_phi: np.ndarray
    raw_delta_theta: np.ndarray
    interpolated: bool
    period: float

    @staticmethod
    def _max(tau: np.ndarray, d: np.ndarray, last: float | None) -> float:
        if last is not None and len(tau):
            d = d[tau >= tau[-1] - last]
        return float(np.max(np.abs(d))) if len(d) else math.nan

    @property
    def max_abs_dphi(self) -> float:
        return self._max(self.tau, self.delta_phi, None)

    @property
    def max_abs_dtheta(self) -> float:
        return self._max(self.tau, self.delta_theta, None)

    @property
    def raw_max_abs_dphi(self) -> float:
        return self._max(self.raw_tau, self.raw_delta_phi, None)

    @property
    def raw_max_abs_dtheta(self) -> float:
        return self._max(self.raw_tau, self.raw_delta_theta, None)

    def end_figures(self, periods: int = END_PERIODS) -> dict[str, float]:
        """max |dphi|, |dtheta| aligned and raw over the last `periods` drive periods."""
        last = periods * self.period
        return {"end_max_abs_dphi": self._max(self.tau, self.delta_phi, last),
                "end_max_abs_dtheta": self._max(self.tau, self.delta_theta, last),
                "end_raw_max_abs_dphi": self._max(self.raw_tau, self.raw_delta_phi, last),
                "end_raw_max_abs_dtheta": self._max(self.raw_tau, self.raw_delta_theta, last)}

    def __repr__(self) -> str:
        return (f"Pointwise({len(self.tau)} samples, max|dphi|={self.max_abs_dphi:.3g}, "
                f"max|dtheta|={self.max_abs_dtheta:.3g}, shift_Psi1={self.shift_Psi1:.3g})")


@dataclass(frozen=True)
class Difference:
    """One run against the reference (B - A).

    Attributes
    ----------
    label : str
        The run's label.
    params_differ : list of (name, value_ref, value)
        Parameters, model and solver settings that differ (exact float comparison).
    d_a1, d_a2 : ndarray
        Envelope differences a_B - a_A on `Comparison.envelope_tau`.
    d_steady_a1, d_steady_a2 : float
        Steady amplitude differences (first-harmonic fit over the last drive periods).
    d_settle_tau_phi, d_settle_tau_theta : float
        Settling-time differences (nan if either run has not settled).
    pointwise : Pointwise or None
        Phase-aligned differences, only when both runs share the drive frequency.
    pointwise_note : str
        Why `pointwise` is None, or how it was aligned.
    """

    label: str
    params_differ: list
    d_a1: np.ndarray
    d_a2: np.ndarray
    d_steady_a1: float
    d_steady_a2: float
    d_settle_tau_phi: float
    d_settle_tau_theta: float
    pointwise: Pointwise | None
    pointwise_note: str

    def _extreme(self, d: np.ndarray) -> float:
        """The signed value of largest magnitude (nan if empty)."""
        return float(d[np.argmax(np.abs(d))]) if len(d) else math.nan

    @property
    def max_d_a1(self) -> float:
        """Envelope difference a1_B - a1_A of largest magnitude, with its sign."""
        return self._extreme(self.d_a1)

    @property
    def max_d_a2(self) -> float:
        return self._extreme(self.d_a2)

    def __repr__(self) -> str:
        return (f"Difference({self.label}: {len(self.params_differ)} settings differ, max da1={self.max_d_a1:.3g}, "
                f"max da2={self.max_d_a2:.3g}, pointwise={'yes' if self.pointwise else 'no'})")


@dataclass(frozen=True)
class Comparison:
    """Two or more runs compared with the first.

    Attributes
    ----------
    labels : tuple of str
        One per run; ``labels[0]`` is the reference.
    envelope_tau : ndarray
        The common envelope grid.
    envelopes : tuple of RunEnvelope
        Every run's envelopes on that grid.
    steady : tuple of SteadyState or None
        Each run's end state (None for a run shorter than one drive period).
    differences : tuple of Difference
        Runs 2, 3, ... against the first.
    omega1 : tuple of float
        Each run's omega1 (rad/s), to give taus in seconds.
    """

    labels: tuple
    envelope_tau: np.ndarray
    envelopes: tuple
    steady: tuple = field(repr=False)
    differences: tuple
    omega1: tuple

    @property
    def reference(self) -> str:
        return self.labels[0]

    @property
    def identical(self) -> bool:
        """No setting differs and every envelope and aligned pointwise difference is exactly 0."""
        for d in self.differences:
            if d.params_differ or np.any(d.d_a1 != 0) or np.any(d.d_a2 != 0):
                return False
            if d.pointwise is None or d.pointwise.max_abs_dphi != 0 or d.pointwise.max_abs_dtheta != 0:
                return False
        return True

    def summary(self) -> dict[str, Any]:
        """Every figure of the comparison as plain numbers (what ``gyroviz compare --json`` prints)."""

        def ss(s, key):
            return getattr(s, key) if s is not None else math.nan

        runs = []
        for label, env, s, w1 in zip(self.labels, self.envelopes, self.steady, self.omega1):
            runs.append({"label": label, "envelope": env.source,
                         "steady_a1": ss(s, "a1"), "steady_a2": ss(s, "a2"),
                         "settle_tau_phi": ss(s, "settle_tau_phi"), "settle_tau_theta": ss(s, "settle_tau_theta"),
                         "settle_s_phi": ss(s, "settle_tau_phi") / w1, "settle_s_theta": ss(s, "settle_tau_theta") / w1})
        diffs = []
        for d in self.differences:
            w1 = self.omega1[0]
            pw = d.pointwise
            diffs.append({
                "label": d.label, "against": self.reference,
                "params_differ": [{"name": n, "reference": a, "value": b} for n, a, b in d.params_differ],
                "envelope": {"max_d_a1": d.max_d_a1, "max_d_a2": d.max_d_a2,
                             "end_d_a1": float(d.d_a1[-1]) if len(d.d_a1) else math.nan,
                             "end_d_a2": float(d.d_a2[-1]) if len(d.d_a2) else math.nan,
                             "rms_d_a1": _rms(d.d_a1), "rms_d_a2": _rms(d.d_a2)},
                "steady": {"d_a1": d.d_steady_a1, "d_a2": d.d_steady_a2},
                "settling": {"d_tau_phi": d.d_settle_tau_phi, "d_tau_theta": d.d_settle_tau_theta,
                             "d_s_phi": d.d_settle_tau_phi / w1, "d_s_theta": d.d_settle_tau_theta / w1},
                "pointwise": None if pw is None else {
                    "max_abs_dphi": pw.max_abs_dphi, "max_abs_dtheta": pw.max_abs_dtheta,
                    "shift_Psi1": pw.shift_Psi1, "shift_tau": pw.shift_tau,
                    "raw_max_abs_dphi": pw.raw_max_abs_dphi, "raw_max_abs_dtheta": pw.raw_max_abs_dtheta,
                    **pw.end_figures(), "end_periods": END_PERIODS,
                    "samples": len(pw.tau), "interpolated": pw.interpolated},
                "pointwise_note": d.pointwise_note,
            })
        t = self.envelope_tau
        return {"reference": self.reference, "runs": runs, "differences": diffs,
                "envelope_grid": {"points": len(t), "tau_start": float(t[0]) if len(t) else math.nan,
                                  "tau_end": float(t[-1]) if len(t) else math.nan},
                "identical": self.identical}


def _rms(d: np.ndarray) -> float:
    return float(np.sqrt(np.mean(d * d))) if len(d) else math.nan


def parameter_diff(a, b) -> list:
    """(name, value_a, value_b) of every parameter, the model and solver setting in which runs
    `a` and `b` differ."""
    out = [(k, getattr(a.params, k), getattr(b.params, k)) for k in PARAM_NAMES
           if getattr(a.params, k) != getattr(b.params, k)]
    if a.model != b.model:
        out.append(("model", a.model, b.model))
    if a.samples_per_period != b.samples_per_period:
        out.append(("samples_per_period", a.samples_per_period, b.samples_per_period))
    for k in ("rtol", "atol"):
        va, vb = getattr(a.stats, k, math.nan), getattr(b.stats, k, math.nan)
        if va != vb and not (math.isnan(va) and math.isnan(vb)):
            out.append((k, va, vb))
    return out


def same_drive(a, b) -> str:
    """"" if runs `a` and `b` are driven at the same frequency (same sigma and omega1), else why not."""
    pa, pb = a.params, b.params
    if pa.sigma != pb.sigma:
        return (f"drive frequencies differ (sigma {pa.sigma:g} vs {pb.sigma:g}): the phases drift apart, "
                "so a pointwise difference would measure the drift, not the motion; compare the envelopes")
    if pa.omega1 != pb.omega1:
        return (f"omega1 differs ({pa.omega1:g} vs {pb.omega1:g} rad/s): the same tau is a different time; "
                "compare the envelopes")
    return ""


def compare_runs(runs: Sequence, envelopes: Sequence | None = None, labels: Sequence[str] | None = None
                 ) -> Comparison:
    """Compare runs 2, 3, ... with the first.

    Parameters
    ----------
    runs : sequence of Run
        Two or more runs (`gyroviz.core.simulate.Run`).
    envelopes : sequence of Envelope or None, optional
        A slow-flow envelope per run (None: that run's own per-period harmonic fit is used).
    labels : sequence of str, optional
        One per run (default "A", "B", "C", ...).

    Returns
    -------
    Comparison
    """
    runs = list(runs)
    if len(runs) < 2:
        raise ParameterError(f"{len(runs)} run(s) given: a comparison needs at least 2")
    envelopes = list(envelopes) if envelopes is not None else [None] * len(runs)
    if len(envelopes) != len(runs):
        raise ParameterError(f"{len(envelopes)} envelopes for {len(runs)} runs: give one per run (or None)")
    labels = list(labels) if labels is not None else [chr(ord("A") + i) for i in range(len(runs))]
    if len(labels) != len(runs) or len(set(labels)) != len(labels):
        raise ParameterError(f"labels {labels!r} are not allowed: one distinct label per run")
    for label, r in zip(labels, runs):
        if len(r) < 2:
            raise ParameterError(f"run {label} has {len(r)} sample(s): a comparison needs at least 2 per run")

    raw = [_envelope_of(r, e) for r, e in zip(runs, envelopes)]
    grid = _envelope_grid(runs, raw)
    envs = tuple(RunEnvelope(np.interp(grid, t, a1), np.interp(grid, t, a2), src) for t, a1, a2, src in raw)
    steady = tuple(r.end_state() for r in runs)
    ref, ref_ss = runs[0], steady[0]

    def d(s, key):
        if ref_ss is None or s is None:
            return math.nan
        return getattr(s, key) - getattr(ref_ss, key)

    diffs = []
    for label, r, env, s in zip(labels[1:], runs[1:], envs[1:], steady[1:]):
        why = same_drive(ref, r)
        pw = None if why else _pointwise(ref, r)
        if pw is None and not why:
            why = "the runs do not overlap by a whole drive period"
        elif pw is not None:
            why = (f"B shifted by dPsi1 = {pw.shift_Psi1:+.4g} rad (dtau = {pw.shift_tau:+.4g}) "
                   "to align the drive phases")
        diffs.append(Difference(label, parameter_diff(ref, r), env.a1 - envs[0].a1, env.a2 - envs[0].a2,
                                d(s, "a1"), d(s, "a2"), d(s, "settle_tau_phi"), d(s, "settle_tau_theta"), pw, why))
    return Comparison(tuple(labels), grid, envs, steady, tuple(diffs), tuple(r.params.omega1 for r in runs))


def _envelope_of(run, envelope) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    if envelope is not None and len(envelope.tau) >= 2:
        return np.asarray(envelope.tau), np.asarray(envelope.a1), np.asarray(envelope.a2), "slow flow"
    h = run.envelope()
    if len(h.tau) < 2:
        raise ParameterError(f"a run of tau {run.tau[0]:g}..{run.tau[-1]:g} is shorter than two drive "
                             "periods: it has no envelope to compare")
    return h.tau, h.a1, h.a2, "harmonic fit"


def _envelope_grid(runs, raw) -> np.ndarray:
    lo = max(t[0] for t, *_ in raw)
    hi = min(t[-1] for t, *_ in raw)
    if hi <= lo:
        raise ParameterError("the runs' envelopes do not overlap in time; there is nothing to compare")
    step = max(r.params.drive_period for r in runs)
    n = math.floor((hi - lo) / step * (1 + 1e-12)) + 1
    return lo + step * np.arange(max(n, 2)) if n >= 2 else np.array([lo, hi])


def common_grid(a, b) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray], str]:
    """Runs `a` and `b` on a common sample grid: (tau, [phi, theta, dphi, dtheta] of a, the same
    of b, which was interpolated: "" / "A" / "B"). See the module docstring."""
    ha, hb = a.tau[1] - a.tau[0], b.tau[1] - b.tau[0]
    keys = ("phi", "theta", "dphi", "dtheta")
    if ha == hb and a.tau[0] == b.tau[0]:
        n = min(len(a), len(b))
        return a.tau[:n], [getattr(a, k)[:n] for k in keys], [getattr(b, k)[:n] for k in keys], ""
    lo, hi = max(a.tau[0], b.tau[0]), min(a.tau[-1], b.tau[-1])
    if hi <= lo:
        raise ParameterError("the two runs do not overlap in time; there is nothing to compare")
    coarse, fine, which = (a, b, "B") if ha >= hb else (b, a, "A")
    sel = (coarse.tau >= lo) & (coarse.tau <= hi)
    tau = coarse.tau[sel]
    on_coarse = [getattr(coarse, k)[sel] for k in keys]
    on_fine = hermite(fine, tau)
    return (tau, on_coarse, on_fine, which) if which == "B" else (tau, on_fine, on_coarse, which)


def hermite(run, tau: np.ndarray) -> list[np.ndarray]:
    """[phi, theta, dphi, dtheta] of `run` at `tau` (within its span): cubic Hermite for the
    angles from the samples and their derivatives, linear for the rates."""
    x = run.tau
    i = np.clip(np.searchsorted(x, tau, side="right") - 1, 0, len(x) - 2)
    h = x[i + 1] - x[i]
    s = (tau - x[i]) / h
    h00, h10 = (1 + 2 * s) * (1 - s) ** 2, s * (1 - s) ** 2
    h01, h11 = s * s * (3 - 2 * s), s * s * (s - 1)

    def cubic(y, dy):
        return h00 * y[i] + h10 * h * dy[i] + h01 * y[i + 1] + h11 * h * dy[i + 1]

    return [cubic(run.phi, run.dphi), cubic(run.theta, run.dtheta),
            np.interp(tau, x, run.dphi), np.interp(tau, x, run.dtheta)]


def _pointwise(a, b) -> Pointwise | None:
    """Phase-aligned phi_B - phi_A (same drive frequency p assumed)."""
    tau, ca, cb, which = common_grid(a, b)
    p = a.params.p
    period = 2 * math.pi / p
    if (tau[-1] - tau[0]) < period * (1 - 1e-9):
        return None
    # amplitude-weighted mean phase difference of the first harmonics over the last (at most
    # END_PERIODS) whole periods, where a settled run's phase is constant: per period k,
    # Z_k = mean(phi e^{-i p tau}) = (a/2) e^{-i Psi}, so sum Z_B conj(Z_A) has the angle -(Psi_B - Psi_A)
    n = max(round(period / (tau[1] - tau[0])), 1)
    m = min(len(tau) // n, END_PERIODS)
    blocks = slice(len(tau) - m * n, len(tau))
    e = np.exp(-1j * p * tau[blocks])
    za = (ca[0][blocks] * e).reshape(m, n).mean(axis=1)
    zb = (cb[0][blocks] * e).reshape(m, n).mean(axis=1)
    cross = np.sum(zb * np.conj(za))
    shift = float(-np.angle(cross)) if cross != 0 else 0.0
    if abs(shift) < 1e-12:  # rounding of the products, not a phase: keep the exact sample grid
        shift = 0.0
    dt = shift / p
    raw = (tau, cb[0] - ca[0], cb[1] - ca[1])
    if shift == 0.0:
        return Pointwise(tau, raw[1], raw[2], 0.0, 0.0, *raw, which != "", period)
    inside = (tau + dt >= b.tau[0]) & (tau + dt <= b.tau[-1])
    t = tau[inside]
    shifted = hermite(b, t + dt)
    return Pointwise(t, shifted[0] - ca[0][inside], shifted[1] - ca[1][inside], shift, dt, *raw, True, period)
