"""`simulate()`: the full (exact) or cubic equations integrated by the compiled DOP853."""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal, overload

import numpy as np

from gyroviz.core import dop853
from gyroviz.core.callback_thread import CallbackThread
from gyroviz.core.equations import barriers, energies, rate_code
from gyroviz.core.kinematics import Orientations, orientations
from gyroviz.core.params import Params
from gyroviz.core.progress import Progress
from gyroviz.core.rate import RateProfile
from gyroviz.core.settings import SolverSettings
from gyroviz.core.steady import HarmonicEnvelope, SteadyState, harmonic_envelope, steady_state
from gyroviz.core.window import Window
from gyroviz.errors import ParameterError, SimulationError

# Refuse in-memory runs whose output alone would not fit comfortably in memory (5 float64 per
# sample); a streamed run (keep=False) holds a fixed window and has no such bound.
MAX_SAMPLES = 50_000_000
CHUNK = 8192  # output samples per compiled call: the progress and callback granularity
SWITCH_INTERVAL = 2e-4  # s: the interpreter's switch interval while integrating (`_prompt_return`)


@dataclass(frozen=True)
class SolverStats:
    """Integrator statistics: accepted `steps`, `rejected` steps, RHS evaluations `nfev`,
    integration wall time `elapsed_s` (compilation excluded), the tolerances used, and
    `compile_s`, the time spent before the integration compiling the integrator or loading
    it from numba's cache (0 when it was already loaded; not recorded)."""

    steps: int
    rejected: int
    nfev: int
    elapsed_s: float
    rtol: float
    atol: float
    compile_s: float = field(default=0.0, compare=False)  # a property of the process, not of the run


@dataclass(frozen=True)
class Energies:
    """Dimensionless energies (units of I0 omega1^2) per sample; see `equations.energies`.

    `drive` and `sense` are the mode energies T1 + V1 and T2 + V2 (computed once)."""

    kin_drive: np.ndarray
    pot_drive: np.ndarray
    kin_sense: np.ndarray
    pot_sense: np.ndarray
    total: np.ndarray
    jacobi: np.ndarray

    @cached_property
    def drive(self) -> np.ndarray:
        return self.kin_drive + self.pot_drive

    @cached_property
    def sense(self) -> np.ndarray:
        return self.kin_sense + self.pot_sense


@dataclass(frozen=True, eq=False)
class Run:
    """A simulated trajectory on a uniform grid of `samples_per_period` samples per drive period.

    Attributes
    ----------
    tau, t : ndarray
        Dimensionless time and physical time in seconds (t = tau / omega1).
    phi, dphi, theta, dtheta : ndarray
        Drive angle, its rate d/dtau, sense angle, its rate.
    params : Params
    model : str
        "exact" or "cubic".
    samples_per_period : int
    stats : SolverStats
    settings : SolverSettings or None
        What the run was asked for (None for a run built from a recording that lacks them).
    rate : RateProfile or None
        The input rate omega_z(tau) when it was not the constant params.omega_z.
    """

    tau: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    params: Params
    model: str
    samples_per_period: int
    stats: SolverStats = field(repr=False)
    settings: SolverSettings | None = field(default=None, repr=False)
    rate: RateProfile | None = None

    @property
    def t(self) -> np.ndarray:
        return self.tau / self.params.omega1

    def __len__(self) -> int:
        return len(self.tau)

    @cached_property
    def energy(self) -> Energies:
        return Energies(**energies(self.model, self.params, self.phi, self.dphi, self.theta, self.dtheta))

    def orientations(self) -> Orientations:
        """Substrate, gimbal and plate orientations at every sample (true scale)."""
        psi = self.params.omega_z * self.tau if self.rate is None else self.rate.psi(self.tau)
        return orientations(psi, self.phi, self.theta)

    def envelope(self) -> HarmonicEnvelope:
        """Per-period first-harmonic amplitudes and phases of phi and theta."""
        return harmonic_envelope(self.tau, self.phi, self.theta, self.params.p, self.samples_per_period)

    def steady_state(self, periods: int = 200, tolerance: float = 0.01) -> SteadyState:
        """First-harmonic fit over the last `periods` drive periods, settling taus, peaks."""
        return steady_state(self.tau, self.phi, self.theta, self.params.p, self.samples_per_period,
                            periods, tolerance)

    def end_state(self, periods: int = 200) -> SteadyState | None:
        """`steady_state` over the last `periods` drive periods, or as many whole ones as the run
        has; None for a run shorter than one drive period."""
        available = int((self.tau[-1] - self.tau[0]) / self.params.drive_period * (1 + 1e-9))
        return self.steady_state(min(periods, available)) if available >= 1 else None


@dataclass(frozen=True, eq=False)
class StreamedRun:
    """What a streamed `simulate` (``keep=False``) returns: the run's samples went to the
    callback and are not kept.

    Attributes
    ----------
    params : Params
    model : str
    samples_per_period : int
    stats : SolverStats
    settings : SolverSettings
    samples : int
        Samples handed to the callback (``len()`` too).
    tau_last : float
        Time of the last sample.
    end : ndarray
        The state (phi, dphi, theta, dtheta) at the last sample.
    """

    params: Params
    model: str
    samples_per_period: int
    stats: SolverStats = field(repr=False)
    settings: SolverSettings = field(repr=False)
    samples: int
    tau_last: float
    end: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return self.samples


@overload
def simulate(params: Params, tau_end: float | None = None, *, model: str = "cubic", samples_per_period: int = 32,
             rtol: float = 1e-10, atol: float = 1e-14, progress: bool | None = None,
             callback: Callable[[int, int, np.ndarray, np.ndarray], Any] | None = None,
             rate: RateProfile | None = None, settings: SolverSettings | None = None, keep: Literal[True] = True,
             energy: bool = False) -> Run: ...


@overload
def simulate(params: Params, tau_end: float | None = None, *, model: str = "cubic", samples_per_period: int = 32,
             rtol: float = 1e-10, atol: float = 1e-14, progress: bool | None = None,
             callback: Callable[[int, int, np.ndarray, np.ndarray], Any] | None = None,
             rate: RateProfile | None = None, settings: SolverSettings | None = None, keep: Literal[False],
             energy: bool = False) -> StreamedRun: ...


def simulate(params: Params, tau_end: float | None = None, *, model: str = "cubic", samples_per_period: int = 32,
             rtol: float = 1e-10, atol: float = 1e-14, progress: bool | None = None,
             callback: Callable[[int, int, np.ndarray, np.ndarray], Any] | None = None,
             rate: RateProfile | None = None, settings: SolverSettings | None = None, keep: bool = True,
             energy: bool = False) -> Run | StreamedRun:
    """Integrate the equations of motion from the initial state of `params` to `tau_end`.

    Parameters
    ----------
    params : Params
        Nondimensional parameters and initial conditions.
    tau_end : float, optional
        End of the run in dimensionless time (> 0); the last sample is the last grid point
        not after it.
    model : {"cubic", "exact"}
        "cubic": the truncation at cubic order consistent with the multiple-scales analysis (eqs. 9-10 corrected);
        "exact": the full Lagrangian equations of the gimbal and plate.
    samples_per_period : int
        Output samples per drive period 2 pi / p (>= 4), by 7th-order dense output.
    rtol, atol : float
        Local error tolerances of the DOP853 step control (as in scipy's solve_ivp).
    progress : bool or None
        Progress bar on stderr; None shows it on a terminal once the run passes 1 s. Unless
        False, a first run on a machine also says on stderr that it compiles the integrator.
    callback : callable, optional
        ``callback(start, stop, tau, y)`` after each filled block of samples, with the new
        columns ``y[:, start:stop]`` (rows phi, dphi, theta, dtheta): for writing while running.
        It runs on a helper thread while the next blocks are integrated (`CallbackThread`): calls
        come in order, one at a time, at most three blocks behind, and all have returned
        when `simulate` returns or raises; the first exception one raises is raised by
        `simulate`. Being off the main thread, it cannot install signal handlers, and
        thread-local state (``np.errstate``, say) set around `simulate` does not reach it.
        `tau` and `y` are never overwritten, so the callback may keep references to them.
    rate : RateProfile, optional
        A time-varying input rate omega_z(tau) in place of params.omega_z (the equations then
        carry the Euler torque of its derivative; see `gyroviz.core.rate`).
    settings : SolverSettings, optional
        All of `tau_end`, `model`, `samples_per_period`, `rtol`, `atol` at once (then
        `tau_end` must not be given and the four keywords are ignored). Without it they are
        made into a `SolverSettings` (checked there), which the returned `Run` carries.
    keep : bool, default True
        False streams the run: the samples go to `callback` (required) and only a fixed
        window of them is held, so the memory does not grow with the run and the
        `MAX_SAMPLES` bound does not apply. The callback then returns the index below
        which it needs no sample again (None: it needs them all, nothing is given back),
        and may read only samples from that mark on. Returns a `StreamedRun`.

    energy : bool, default False
        Compute `Run.energy` block by block on the callback's helper thread, beside the
        integration (the same values as computing it afterwards), instead of on first use.
        Only with ``keep=True``.

    Returns
    -------
    Run or StreamedRun
        `StreamedRun` with ``keep=False``.

    Raises
    ------
    ParameterError
        A bad option value.
    SimulationError
        The motion escaped over the softening barrier, or the step size collapsed.
    """
    if not isinstance(params, Params):
        raise ParameterError(f"params={params!r} is not allowed: a gyroviz Params is required")
    if settings is None:
        settings = SolverSettings(tau_end, model, samples_per_period, rtol, atol)  # type: ignore[arg-type]
    elif not isinstance(settings, SolverSettings):
        raise ParameterError(f"settings={settings!r} is not allowed: a gyroviz SolverSettings is required")
    elif tau_end is not None:
        raise ParameterError(f"tau_end={tau_end!r} is not allowed with settings: give the end in the settings")
    tau_end, model, samples_per_period = settings.tau_end, settings.model, settings.samples_per_period
    rtol, atol = settings.rtol, settings.atol
    dtau = settings.dtau(params.drive_period)
    n = settings.samples(params.drive_period)
    if n < 2:
        raise ParameterError(f"tau_end={tau_end!r} is not allowed: shorter than one output sample "
                             f"({dtau:.4g}); use tau_end >= {dtau:.4g}")
    if keep:
        check_fits_in_memory(params, settings)
    if energy and not keep:
        raise ParameterError("energy=True is not allowed with keep=False: a streamed run keeps no energies")
    if not keep and callback is None:
        raise ParameterError("keep=False is not allowed without a callback: the samples would be lost")
    if rate is not None and not isinstance(rate, RateProfile):
        raise ParameterError(f"rate={rate!r} is not allowed: a gyroviz RateProfile or None is required")
    code = rate_code(model, rate)
    packed = rate.packed if rate is not None else None
    q = params.as_array()
    phi_b, theta_b = barriers(params)
    # Past sqrt(2) times the barrier angle the quartic potential is below its value at rest:
    # the motion has gone over the top and runs away.
    limits = np.array([math.sqrt(2) * phi_b, math.sqrt(2) * theta_b])
    window = None if keep else Window(n, dtau)
    if window is None:
        out = np.empty((4, n))
        tau = np.arange(n) * dtau
    else:
        assert callback is not None  # checked above
        out, tau = window.y, window.tau
        callback = _releasing(callback, window)
    parts = None
    if energy:
        parts = {name: np.empty(n) for name in (*Energies.__dataclass_fields__, "drive", "sense")}
        callback = _with_energies(callback, model, params, parts)
    stats = np.zeros(3, dtype=np.int64)
    t_end = (n - 1) * dtau
    state = dop853.start(params.y0)
    # before the clock starts, so that elapsed_s is the integration alone
    compile_s = dop853.prepare(code, notice=progress is not False)
    bar = Progress(f"simulate {model}", t_end, enabled=progress)
    k_done = 0
    elapsed = 0.0
    call = CallbackThread(callback) if callback is not None else None
    try:
        with call or contextlib.nullcontext(), _prompt_return():
            while True:
                k_stop = min(k_done + CHUNK, n)
                t0 = time.perf_counter()
                status = dop853.integrate(code, q, state, out, dtau, k_stop, float(rtol), float(atol), limits, stats,
                                          packed)
                elapsed += time.perf_counter() - t0
                k_new = int(state[2])
                if call is not None and k_new > k_done:
                    if window is not None:
                        window.fill_tau(k_done, k_new)
                        last = out[:, k_new - 1].copy()  # before the callback may release it
                    call(k_done, k_new, tau, out)
                k_done = k_new
                bar.update(state[0])
                if status != dop853.RUNNING:
                    break
    finally:
        bar.close()
    if status == dop853.ESCAPED and not np.all(np.isfinite(state[3:7])):
        raise SimulationError(f"the solution became non-finite at tau={state[0]:.6g}; "
                              "with no softening barrier (alpha <= 0) this means the parameters blow up")
    if status == dop853.ESCAPED:
        y = state[3:7]
        which, angle, top = ("phi", y[0], phi_b) if not (abs(y[2]) > limits[1]) else ("theta", y[2], theta_b)
        start = getattr(params, f"{which}0")
        advice = (f"the initial angle {which}0={start:g} is already past the barrier top"
                  if abs(start) >= top else "lower the drive f0 or the nonlinearity")
        raise SimulationError(f"the motion escaped over the softening barrier at tau={state[0]:.6g}: "
                              f"{which}={angle:.4g} rad (barrier top at |{which}|={top:.4g} rad); {advice}")
    if status == dop853.STEP_TOO_SMALL:
        raise SimulationError(f"the step size collapsed at tau={state[0]:.6g} (phi={state[3]:.4g}, "
                              f"theta={state[5]:.4g}); the equations are too stiff or singular there")
    solver = SolverStats(int(stats[0]), int(stats[1]), int(stats[2]), elapsed, float(rtol), float(atol), compile_s)
    if window is not None:
        return StreamedRun(params, model, samples_per_period, solver, settings, k_done, (k_done - 1) * dtau, last)
    run = Run(tau, out[0], out[1], out[2], out[3], params, model, samples_per_period, solver, settings, rate)
    if parts is not None:  # the cached properties' slots, filled beside the integration
        sums = {name: parts.pop(name) for name in ("drive", "sense")}
        run.__dict__["energy"] = Energies(**parts)
        run.energy.__dict__.update(sums)
    return run


@contextlib.contextmanager
def _prompt_return():
    """Hand the interpreter lock back to the integrating thread promptly while it runs.

    Each compiled call fills a block in a few milliseconds without the lock, then needs it
    for a moment to go on. A thread beside it that computes in Python (the callback, an
    import) keeps the lock for up to the switch interval before giving it up, 5 ms by
    default: the integrator would wait about as long as it computes. A short interval while
    integrating keeps that wait small; the previous one is restored after the last of the
    runs integrating at once (a study runs several on threads) has ended."""
    import sys

    with _SWITCH["lock"]:
        if _SWITCH["runs"] == 0:
            _SWITCH["before"] = sys.getswitchinterval()
            sys.setswitchinterval(min(_SWITCH["before"], SWITCH_INTERVAL))
        _SWITCH["runs"] += 1
    try:
        yield
    finally:
        with _SWITCH["lock"]:
            _SWITCH["runs"] -= 1
            if _SWITCH["runs"] == 0:
                sys.setswitchinterval(_SWITCH["before"])


_SWITCH: dict[str, Any] = {"lock": threading.Lock(), "runs": 0, "before": 0.005}


def _with_energies(callback: Callable | None, model: str, params: Params, parts: dict[str, np.ndarray]):
    """`callback` (if any), then the energies of the block into `parts`."""
    def call(start: int, stop: int, tau: np.ndarray, y: np.ndarray):
        mark = callback(start, stop, tau, y) if callback is not None else None
        block = energies(model, params, y[0, start:stop], y[1, start:stop], y[2, start:stop], y[3, start:stop])
        for name, values in block.items():
            parts[name][start:stop] = values
        np.add(block["kin_drive"], block["pot_drive"], out=parts["drive"][start:stop])
        np.add(block["kin_sense"], block["pot_sense"], out=parts["sense"][start:stop])
        return mark

    return call


def check_fits_in_memory(params: Params, settings: SolverSettings) -> None:
    """Refuse a run kept in memory (the whole `Run`) with more than `MAX_SAMPLES` samples.

    Raises
    ------
    ParameterError
        Naming the settings, the sample count and the bound.
    """
    n = settings.samples(params.drive_period)
    if n > MAX_SAMPLES:
        raise ParameterError(f"tau_end={settings.tau_end!r} with samples_per_period={settings.samples_per_period} "
                             f"gives {n} samples; at most {MAX_SAMPLES} are allowed in memory (a longer run can "
                             "be streamed to a recording: simulate(..., keep=False) with the recorder's callback)")


def _releasing(callback: Callable, window: Window) -> Callable[[int, int, np.ndarray, np.ndarray], None]:
    """`callback`, then the samples below the mark it returns go back to the system."""
    def call(start: int, stop: int, tau: np.ndarray, y: np.ndarray) -> None:
        mark = callback(start, stop, tau, y)
        if mark is not None:
            window.release(min(int(mark), stop))

    return call
