"""The run summary as markdown: end state, beat period (measured and predicted), parameters.

The beat itself is measured in `gyroviz.core.beat`; this module only writes it out.
"""

from __future__ import annotations

import math

from gyroviz.core.beat import Beat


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
    """The markdown of the summary panel: short lines, so it reads in a narrow panel. `run` is a
    `Run` or a `StreamedRun`."""
    p = run.params
    w1 = p.omega1
    tau_end = float(run.tau_last if hasattr(run, "tau_last") else run.tau[-1])
    L = [f"### {name or 'gyroviz run'}", "",
         f"{run.model} equations · τ 0 … {tau_end:.6g} · t 0 … {seconds(tau_end / w1)} "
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
    L += [f"| {SYMBOLS.get(k, k)} | {v:.6g}{' ¹' if k == 'j1' and v != 0 and abs(v) < 1e-12 else ''} |"
          for k, v in p.to_dict().items()]
    if p.j1 != 0 and abs(p.j1) < 1e-12:
        L += ["", f"¹ j₁ = {p.j1:.2g} is round-off of (I_z − I_x − I_y)/I₀, zero for a thin planar gimbal "
                  "frame; the motion is bit-identical to j₁ = 0"]
    s = run.stats
    L += ["", f"**Solver**: DOP853, {s.steps:,} steps ({s.rejected} rejected), {s.nfev:,} RHS evaluations, "
          f"{s.elapsed_s:.2f} s, rtol {s.rtol:g}, atol {s.atol:g}", ""]
    L += [f"- {n}" for n in notes]
    return "\n".join(L).rstrip() + "\n"
