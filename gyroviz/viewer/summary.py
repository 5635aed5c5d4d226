"""The run summary: beat period (measured and predicted), steady state, parameters, as markdown."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Beat:
    """Drive<->sense energy exchange seen in the envelope a1(tau).

    Attributes
    ----------
    measured_tau : float
        Median spacing of successive maxima of a1 (nan if fewer than two clear maxima).
    predicted_tau : float
        2 pi / omega_z: the beat of the linear normal modes sqrt(1 + omega_z^2/4) +- omega_z/2.
    exchanges : int
        Number of clear maxima of a2: energy handed from the drive to the sense mode.
    omega1 : float
        To turn tau into seconds (t = tau / omega1).
    """

    measured_tau: float
    predicted_tau: float
    exchanges: int
    omega1: float

    @property
    def measured_s(self) -> float:
        return self.measured_tau / self.omega1

    @property
    def predicted_s(self) -> float:
        return self.predicted_tau / self.omega1


def _maxima(tau: np.ndarray, a: np.ndarray, drop: float = 0.05) -> np.ndarray:
    """tau of the clear maxima of `a`: each one rises and then falls by more than `drop` times
    the range of `a` (a zigzag filter, so ripple and noise do not count)."""
    if len(a) < 3 or not np.ptp(a) > 0:
        return np.empty(0)
    delta = drop * float(np.ptp(a))
    peaks, rising = [], False
    lo = hi = float(a[0])
    ihi = 0
    for i, v in enumerate(a.tolist()):
        if v > hi:
            hi, ihi = v, i
        if v < lo:
            lo = v
        if not rising and v - lo > delta:
            rising, hi, ihi = True, v, i
        elif rising and hi - v > delta:
            peaks.append(ihi)
            rising, lo = False, v
    return _refine(np.asarray(tau, float), np.asarray(a, float), np.asarray(peaks, dtype=int))


def _refine(tau: np.ndarray, a: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """Each maximum as the vertex of a least-squares parabola over +-15 % of the peak spacing,
    so a ripple on the envelope (e.g. the per-period maxima of a sampled sine) does not move it."""
    if len(peaks) == 0:
        return np.empty(0)
    gaps = np.diff(peaks)
    out = []
    for j, i in enumerate(peaks):
        near = [g for g in (gaps[j - 1] if j > 0 else None, gaps[j] if j < len(gaps) else None) if g]
        w = max(2, int(0.15 * (min(near) if near else len(a) / 10)))
        lo, hi = max(0, i - w), min(len(a), i + w + 1)
        x = tau[lo:hi] - tau[i]
        if hi - lo < 5:
            out.append(tau[i])
            continue
        c2, c1, _ = np.polyfit(x, a[lo:hi], 2)
        shift = -c1 / (2 * c2) if c2 < 0 else 0.0
        out.append(tau[i] + float(np.clip(shift, x[0], x[-1])))
    return np.asarray(out)


def peak_envelope(run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tau, max |phi|, max |theta|) over each drive period of a run: its measured envelope."""
    spp = run.samples_per_period
    m = (len(run) - 1) // spp
    if m < 1:
        return np.empty(0), np.empty(0), np.empty(0)
    tau = run.tau[: m * spp].reshape(m, spp)[:, spp // 2]
    return (tau, np.abs(run.phi[: m * spp]).reshape(m, spp).max(axis=1),
            np.abs(run.theta[: m * spp]).reshape(m, spp).max(axis=1))


def beat(tau: np.ndarray, a1: np.ndarray, a2: np.ndarray, params) -> Beat:
    """Measure the beat period from an envelope (per-period a1, a2 on a uniform tau grid)."""
    peaks = _maxima(np.asarray(tau), np.asarray(a1))
    measured = float(np.median(np.diff(peaks))) if len(peaks) >= 2 else math.nan
    predicted = 2 * math.pi / params.omega_z if params.omega_z else math.inf
    return Beat(measured, predicted, int(len(_maxima(np.asarray(tau), np.asarray(a2)))), params.omega1)


def _g(x: float, fmt: str = ".4g") -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def seconds(x: float) -> str:
    """A duration with a readable unit: 5.02 s, 333 µs."""
    if not math.isfinite(x):
        return "—"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6)):
        if abs(x) >= scale or unit == "µs":
            return f"{x / scale:.4g} {unit}"
    return f"{x:g} s"


SYMBOLS = {"omega_z": "ω_z", "f0": "f₀", "c1": "c₁", "c2": "c₂", "alpha1": "α₁", "alpha2": "α₂", "j1": "j₁",
           "j2": "j₂", "j3": "j₃", "j4": "j₄", "w": "w", "sigma": "σ", "phi0": "φ₀", "dphi0": "φ'₀",
           "theta0": "θ₀", "dtheta0": "θ'₀", "omega1": "ω₁ (rad/s)"}


def markdown(run, *, beat_info: Beat, steady=None, slow=None, exaggerate: float, exaggerate_turn: float,
             decimation: str, name: str | None = None, notes=()) -> str:
    """The markdown of the summary panel: short lines, so it reads in a narrow panel."""
    p = run.params
    w1 = p.omega1
    L = [f"### {name or 'gyroviz run'}", "",
         f"{run.model} equations · τ 0 … {run.tau[-1]:.6g} · t 0 … {seconds(run.tau[-1] / w1)} "
         f"(ω₁ = 2π·{w1 / (2 * math.pi):.6g} Hz) · {len(run):,} samples", ""]
    if steady is not None:
        settle = max(steady.settle_tau_phi, steady.settle_tau_theta)
        title = "End state" if p.f0 > 0 else "At the end of the free decay (f₀ = 0)"
        L += [f"**{title}** (last {steady.periods} drive periods, φ ≈ a cos(pτ − Ψ))", "",
              f"- drive φ: a₁ = {_g(steady.a1)} rad, Ψ₁ = {_g(steady.Psi1, '+.4f')}",
              f"- sense θ: a₂ = {_g(steady.a2)} rad, Ψ₂ = {_g(steady.Psi2, '+.4f')}"]
        if slow is not None:
            L.append(f"- slow flow at the end: a₁ = {_g(float(slow.a1[-1]))}, a₂ = {_g(float(slow.a2[-1]))}")
        if p.f0 > 0:
            L.append(f"- settles (1 %) at t = {seconds(settle / w1) if math.isfinite(settle) else 'not yet: run longer'}")
        L += [f"- envelope peaks: a₁ = {_g(steady.peak_a1)}, a₂ = {_g(steady.peak_a2)}", ""]
    b = beat_info
    if math.isfinite(b.measured_tau):
        off = f" ({100 * (b.measured_tau / b.predicted_tau - 1):+.2f} %)" if math.isfinite(b.predicted_tau) else ""
        measured = f"{seconds(b.measured_s)} (τ = {b.measured_tau:.5g}){off}"
    else:
        measured = "— (fewer than two maxima of a₁)"
    L += ["**Beat** (drive ↔ sense energy exchange)", "",
          f"- measured from the envelope a₁(τ): {measured}",
          f"- predicted 2π/ω_z (modes 1 ± ω_z/2): {seconds(b.predicted_s)} (τ = {_g(b.predicted_tau, '.5g')})",
          f"- drive → sense exchanges seen: {b.exchanges}", "",
          f"**3D view**: φ, θ ×{exaggerate:g}, Ω_z·t ×{exaggerate_turn:g} (1 = true scale; plots are never "
          f"exaggerated) · {decimation}", "",
          "**Parameters** (eq. 8)", "", "| | |", "|---|---|"]
    L += [f"| {SYMBOLS.get(k, k)} | {v:.6g} |" for k, v in p.to_dict().items()]
    s = run.stats
    L += ["", f"**Solver**: DOP853, {s.steps:,} steps ({s.rejected} rejected), {s.nfev:,} RHS evaluations, "
          f"{s.elapsed_s:.2f} s, rtol {s.rtol:g}, atol {s.atol:g}", ""]
    L += [f"- {n}" for n in notes]
    return "\n".join(L).rstrip() + "\n"
