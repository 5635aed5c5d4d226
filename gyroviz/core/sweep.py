"""`sweep()`: quasi-static frequency sweeps up or down in sigma, carrying the state along.

At each sigma the motion starts from where the previous sigma left it and runs until the
amplitudes settle, so a sweep follows one stable branch until it ends at a fold and then
jumps: the hysteresis of the multi-valued response shows as different up and down curves.

With the full equations ("cubic", "exact") each step lasts a whole number of drive periods,
so the drive phase p tau is 0 mod 2 pi when the next step (with its new p) starts at tau = 0:
the carried state meets a continuous drive. The slow flow carries A1, A2, which are defined
relative to the drive phase, for the same reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from gyroviz.core import modulation as mod
from gyroviz.core.params import Params
from gyroviz.core.progress import Progress
from gyroviz.core.reprs import short_repr
from gyroviz.core.response import Branches, check_sigma
from gyroviz.core.results import AmplitudePhase
from gyroviz.core.simulate import simulate
from gyroviz.core.slowflow import integrate_states, settle
from gyroviz.core.steady import fit_harmonic
from gyroviz.core.study import CLASSES, SETTLED, SETTLING, classify
from gyroviz.errors import ParameterError

SWEEP_MODELS = ("slowflow", "cubic", "exact")
DIRECTIONS = ("up", "down")


@dataclass(frozen=True, eq=False)
class Sweep(AmplitudePhase):
    """Settled first-harmonic response at each sigma of a quasi-static sweep, in sweep order.

    Attributes
    ----------
    sigma, a1, a2, Psi1, Psi2 : ndarray
        Detuning and the settled amplitudes and phase lags (phi ~ a1 cos(p tau - Psi1)).
    settled : ndarray of bool
        The amplitudes changed by less than `tol` over the last settling chunk.
    tau : ndarray
        Time spent at each sigma.
    a1_range, a2_range : ndarray, shape (n, 2)
        Smallest and largest amplitude over the last chunk: a wide range means the motion
        never settles there (a slow modulation past a Hopf point, or a step still jumping).
    direction : str
        "up" (sigma ascending) or "down".
    model : str
        "slowflow", "cubic" or "exact".
    params : Params
    elapsed_s : float
    classes : ndarray of int
        Per step 0 settled, 1 still settling (a slow transient: the slow flow from where the
        step stopped comes to rest on a stable state, but the step had not settled when its
        run-on ended), 2 modulated (it does not: past a Hopf point), as
        `gyroviz.core.study.classify` decides at the chunk cap.

    `records` (each with the direction), `to_dict` and `plot` (points joined in sweep order)
    come from `gyroviz.core.results.AmplitudePhase`.
    """

    COLUMNS: ClassVar[tuple[str, ...]] = ("sigma", "a1", "a2", "Psi1", "Psi2", "settled", "tau")
    SETTINGS: ClassVar[tuple[str, ...]] = ("direction", "model", "elapsed_s", "a1_range", "a2_range", "classes")

    sigma: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    Psi1: np.ndarray
    Psi2: np.ndarray
    settled: np.ndarray
    tau: np.ndarray
    a1_range: np.ndarray
    a2_range: np.ndarray
    direction: str
    model: str
    params: Params = field(repr=False)
    elapsed_s: float = 0.0
    classes: np.ndarray | None = field(default=None, repr=False)

    def __repr__(self) -> str:
        return short_repr(self)

    def __len__(self) -> int:
        return len(self.sigma)

    def records(self) -> list[dict[str, Any]]:
        """One dict per sigma, in sweep order, with its class (settled, settling, modulated), the
        amplitude ranges of the last chunk and the sweep's direction."""
        cls = self.classes if self.classes is not None else np.where(self.settled, 0, -1)
        return [{**r, "class": CLASSES[k] if k >= 0 else None,
                 "a1_range": [float(r1[0]), float(r1[1])], "a2_range": [float(r2[0]), float(r2[1])],
                 "direction": self.direction}
                for r, k, r1, r2 in zip(super().records(), cls, self.a1_range, self.a2_range)]

    def _draw(self, ax, x, y, **kw) -> None:
        ax.plot(x, y, marker="o", markersize=2.5, linewidth=0.8, **kw)


def on_state(params: Params, sigma: float, a1: float, Psi1: float, a2: float, Psi2: float) -> Params:
    """`params` at `sigma` starting on the steady state (a1, Psi1, a2, Psi2): phi = a1 cos(p tau -
    Psi1), theta likewise, at tau = 0. A sweep from it follows that branch, whether or not a sweep
    from rest would reach it."""
    p = 1.0 + sigma
    return params.replace(sigma=sigma, phi0=a1 * math.cos(Psi1), dphi0=p * a1 * math.sin(Psi1),
                          theta0=a2 * math.cos(Psi2), dtheta0=p * a2 * math.sin(Psi2))


def unvisited(branches: Branches, sweeps: Sequence[Sweep],
              rel: float = 0.05) -> list[tuple[float, float, float, float, float]]:
    """Stable stretches of `branches` that no sweep point lies on (within `rel` of a1), inside
    the sweeps' sigma range: one (sigma, a1, Psi1, a2, Psi2) from the middle of each.

    A quasi-static sweep from rest reaches a branch only if a stable path leads to it; an isolated
    or Hopf-bounded branch is met or missed by the accident of the grid step. Sweeping from these
    states as well makes every stable branch show, whatever the grid.
    """
    lo = min(float(np.min(sw.sigma)) for sw in sweeps)
    hi = max(float(np.max(sw.sigma)) for sw in sweeps)
    out = []
    for c in branches.curves:
        for i0, i1 in c.segments():
            if not c.stable[i0] or i1 - i0 < 3:
                continue
            sig, a1 = c.sigma[i0:i1], c.a1[i0:i1]
            order = np.argsort(sig)
            inside = (sig >= lo) & (sig <= hi)
            if not inside.any():
                continue
            hit = False
            for sw in sweeps:
                near = (sw.sigma >= sig.min()) & (sw.sigma <= sig.max())
                if near.any():
                    ref = np.interp(sw.sigma[near], sig[order], a1[order])
                    hit = hit or bool(np.any(np.abs(sw.a1[near] - ref) <= rel * ref))
            if not hit:
                k = i0 + int(np.flatnonzero(inside)[len(np.flatnonzero(inside)) // 2])
                out.append((float(c.sigma[k]), float(c.a1[k]), float(c.Psi1[k]), float(c.a2[k]), float(c.Psi2[k])))
    return out


def _chunk_tau(params: Params, model: str) -> float:
    """The settling chunk: one slow time 1/c for the full models, 4/c for the (cheap) slow flow."""
    c = max(min(params.c1, params.c2), 1e-7)
    return min((4.0 if model == "slowflow" else 1.0) / c, 4e6)


def sweep(params: Params, sigma: ArrayLike, direction: str = "up", model: str = "slowflow", *,
          chunk_tau: float | None = None, max_chunks: int | None = None, tol: float | None = None, run_on: int = 3,
          fit_periods: int = 200, samples_per_period: int = 8, rtol: float = 1e-9, atol: float = 1e-14,
          progress: bool | None = None,
          callback: Callable[[int, float, float, float], None] | None = None) -> Sweep:
    """Sweep sigma quasi-statically over `sigma` in the given direction.

    Parameters
    ----------
    params : Params
        Parameters and the initial state at the first sigma (default: at rest).
    sigma : array_like
        Detunings; sorted ascending for "up", descending for "down".
    direction : {"up", "down"}
    model : {"slowflow", "cubic", "exact"}
        The slow flow (milliseconds per step) or the full equations of motion.
    chunk_tau : float, optional
        Settling is checked every `chunk_tau` (default 1/min(c1, c2), 4/min(c1, c2) for the
        slow flow); a step ends when a1 and a2 change by less than `tol` (relative) over a
        chunk and the changes decay fast enough that the rest is below `tol` too (`settled`),
        or at the cap of `max_chunks` chunks unless it runs on (see `run_on`). Defaults: tol
        1e-3 and 20 chunks for the full models, 1e-5 and 60 chunks for the slow flow.
    run_on : int
        A step still unsettled after `max_chunks` chunks is classified (`classes`): if it is
        still settling (the slow flow from where it stopped comes to rest on a stable steady
        state: a slow transient, typically near a fold) it runs on from where it stopped, up to
        `run_on` more times `max_chunks` chunks, until it settles; a modulated step does not.
    fit_periods : int
        Full models: drive periods of the harmonic fit at the end of each chunk.
    samples_per_period, rtol, atol
        Full models: passed to `simulate`.
    progress : bool or None
        A progress bar on stderr (None: only on a terminal, once the sweep takes over 1 s).
    callback : callable, optional
        ``callback(i, sigma, a1, a2)`` after each step.

    Returns
    -------
    Sweep
    """
    if direction not in DIRECTIONS:
        raise ParameterError(f"direction={direction!r} is not allowed; allowed: {', '.join(DIRECTIONS)}")
    if model not in SWEEP_MODELS:
        raise ParameterError(f"model={model!r} is not allowed; allowed: {', '.join(SWEEP_MODELS)}")
    s = check_sigma(sigma, unique=False)
    slow = model == "slowflow"
    # the slow flow costs milliseconds per chunk, so it can afford to settle much further
    tol = (1e-5 if slow else 1e-3) if tol is None else tol
    max_chunks = (60 if slow else 20) if max_chunks is None else max_chunks
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise ParameterError(f"tol={tol!r} is not allowed: 0 < tol < 1")
    if not (isinstance(max_chunks, int) and max_chunks >= 1):
        raise ParameterError(f"max_chunks={max_chunks!r} is not allowed: an integer >= 1")
    if isinstance(run_on, bool) or not (isinstance(run_on, int) and run_on >= 0):
        raise ParameterError(f"run_on={run_on!r} is not allowed: an integer >= 0")
    s = s if direction == "up" else s[::-1]
    T = _chunk_tau(params, model) if chunk_tau is None else float(chunk_tau)
    if not T > 0:
        raise ParameterError(f"chunk_tau={chunk_tau!r} is not allowed: must be > 0")
    t0 = time.perf_counter()
    step = _slow_step if model == "slowflow" else _full_step
    out = np.empty((len(s), 11))
    state = None
    bar = Progress(f"sweep {direction} ({model})", len(s), enabled=progress)
    for i, sig in enumerate(s):
        state, row = step(params, sig, state, T, max_chunks, tol, run_on, model=model, fit_periods=fit_periods,
                          spp=samples_per_period, rtol=rtol, atol=atol)
        out[i] = row
        bar.update(i + 1)
        if callback is not None:
            callback(i, float(sig), row[0], row[1])
    bar.close()
    return Sweep(s, out[:, 0], out[:, 1], out[:, 2], out[:, 3], out[:, 4].astype(bool), out[:, 5],
                 out[:, 6:8], out[:, 8:10], direction, model, params, time.perf_counter() - t0,
                 out[:, 10].astype(int))


class _Settling:
    """Decides when a step has settled from the amplitudes at the ends of successive chunks.

    The transient of the coupled modes decays while it beats at about omega_z/2, so the
    chunk-to-chunk changes shrink unevenly: a step counts as settled when the last two
    changes are both below tol/3 (the remainder of a decay by e^{-1/2} per chunk is then
    below tol), or when nothing moved at all over the first chunk.
    """

    def __init__(self, tol: float):
        self.tol = tol
        self.last: np.ndarray | None = None
        self.changes: list[float] = []

    def update(self, a1: float, a2: float) -> bool:
        new = np.array([a1, a2])
        if self.last is not None:
            self.changes.append(float(np.max(np.abs(new - self.last)) / max(np.max(np.abs(new)), 1e-300)))
        self.last = new
        c = self.changes
        return (len(c) >= 2 and max(c[-2:]) <= self.tol / 3) or (len(c) == 1 and c[0] <= 0.01 * self.tol)


def _slow_step(params, sig, state, T, max_chunks, tol, run_on, **_):
    q = mod.coefficients(params, sig)
    if state is None:
        A1, A2 = mod.initial_amplitudes(params.replace(sigma=sig))
        state = np.array([A1.real, A1.imag, A2.real, A2.imag])
    check = _Settling(tol)
    check.update(*map(float, mod.polar(state)[:2]))
    ok = False
    k = 0
    cls = SETTLING
    while True:
        last = state
        state = settle(q, state, T)
        k += 1
        chunk = None
        ok = check.update(*map(float, mod.polar(state)[:2]))
        if ok:
            break
        if k % max_chunks == 0:
            chunk = _chunk_amplitudes(q, last, T)
            cls = _class(params, sig, False, *mod.polar(state), *chunk)
            if cls != SETTLING or k >= (1 + run_on) * max_chunks:
                break
    # a step cut at the cap has its last chunk's amplitudes already, from its classification
    a1s, a2s = _chunk_amplitudes(q, last, T) if chunk is None else chunk
    a1, a2, P1, P2 = mod.polar(state)
    return state, (a1, a2, P1, P2, ok, k * T, a1s.min(), a1s.max(), a2s.min(), a2s.max(), SETTLED if ok else cls)


def _chunk_amplitudes(q, start: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """a1 and a2 along the slow flow over one chunk of length T from `start`."""
    xs, _states = integrate_states(q, start, np.linspace(0.0, T, 101))
    a1s, a2s = mod.polar(xs)[:2]
    return a1s, a2s


def _full_step(params, sig, state, T, max_chunks, tol, run_on, *, model, fit_periods, spp, rtol, atol):
    p = 1.0 + sig
    period = 2 * math.pi / p
    n_periods = max(math.ceil(T / period), 2 * fit_periods)
    check = _Settling(tol)
    ok = False
    spent = 0.0
    k = 0
    cls = SETTLING
    while True:
        init = params.replace(sigma=sig) if state is None else params.replace(
            sigma=sig, phi0=state[0], dphi0=state[1], theta0=state[2], dtheta0=state[3])
        run = simulate(init, n_periods * period, model=model, samples_per_period=spp, rtol=rtol, atol=atol,
                       progress=False)
        state = np.array([run.phi[-1], run.dphi[-1], run.theta[-1], run.dtheta[-1]])
        spent += run.tau[-1]
        k += 1
        sel = slice(len(run.tau) - fit_periods * spp, None)   # whole periods: no harmonic leaks into the fit
        a1, P1 = fit_harmonic(run.tau[sel], run.phi[sel], p)
        a2, P2 = fit_harmonic(run.tau[sel], run.theta[sel], p)
        ok = check.update(a1, a2)
        if ok:
            break
        if k % max_chunks == 0:
            # the chunk cap: a slow transient runs on from here, a modulated step stops
            env = run.envelope()
            cls = _class(params, sig, False, a1, a2, P1, P2, env.a1, env.a2)
            if cls != SETTLING or k >= (1 + run_on) * max_chunks:
                break
    env = run.envelope()
    return state, (a1, a2, P1, P2, ok, spent, env.a1.min(), env.a1.max(), env.a2.min(), env.a2.max(),
                   SETTLED if ok else cls)


def _class(params, sig, ok, a1, a2, P1, P2, env_a1, env_a2) -> int:
    """Settled, or for a step that did not settle: still settling or modulated."""
    if ok:
        return SETTLED
    cls, _ = classify(params.replace(sigma=sig), a1, a2, P1, P2, env_a1, env_a2)
    return SETTLING if cls == SETTLED else cls
