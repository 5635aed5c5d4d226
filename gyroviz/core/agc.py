"""Amplitude control of the drive in the full model: a discrete controller acting on f0.

A real gyroscope holds its drive amplitude with a slow loop: it measures the amplitude of the
drive pick-off and adjusts the drive torque. `simulate_agc` integrates the equations of motion
(`gyroviz.core.dop853`, the same compiled integrator as `simulate`) in pieces of `every` drive
periods; after each piece it measures the drive amplitude a1 as the first harmonic of phi over
the last drive period,

    a1 = |(2/N) sum_k phi_k e^{-i p tau_k}|  (the N samples of that period),

and updates the torque as the slow flow's integrating loop f0' = f0 (a1_ref - a1) / (a1_ref T)
would over the piece's length D, held constant over it:

    f0 <- f0 exp(D (a1_ref - a1) / (a1_ref T)).

The torque is held between updates (zero-order hold), the right-hand side's stored value at
the update point is evaluated again with the new f0, and the step size carries on, so the
integration is that of `simulate` with a piecewise-constant f0. Without updates (a1 = a1_ref
always) it is `simulate`'s trajectory bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyroviz.core import dop853
from gyroviz.core.equations import F0, NO_RATE, barriers, rate_code, rhs_rate
from gyroviz.core.params import Params
from gyroviz.core.rate import RateProfile
from gyroviz.core.settings import SolverSettings
from gyroviz.core.simulate import Run, SolverStats, check_fits_in_memory
from gyroviz.errors import ParameterError, SimulationError


@dataclass(frozen=True, eq=False)
class ControlledRun:
    """A full-model run with the amplitude loop.

    Attributes
    ----------
    run : Run
        The trajectory (its ``params.f0`` is the torque at the start).
    tau_update : ndarray
        The times of the updates.
    a1 : ndarray
        The drive amplitude measured at each update.
    f0 : ndarray
        The torque set at each update (held until the next).
    a1_ref : float
    agc_time : float
    """

    run: Run
    tau_update: np.ndarray
    a1: np.ndarray
    f0: np.ndarray
    a1_ref: float
    agc_time: float

    def f0_at(self, tau) -> np.ndarray:
        """The torque in force at the times `tau` (the held value)."""
        k = np.searchsorted(self.tau_update, np.asarray(tau, dtype=float), side="right") - 1
        return np.where(k >= 0, self.f0[np.clip(k, 0, None)], self.run.params.f0)


def simulate_agc(params: Params, tau_end: float, *, agc_time: float, a1_ref: float | None = None,
                 rate: RateProfile | None = None, model: str = "cubic", samples_per_period: int = 32,
                 rtol: float = 1e-10, atol: float = 1e-14, every: int = 1) -> ControlledRun:
    """Integrate with the drive amplitude held by a discrete loop on f0 (see the module docstring).

    Parameters
    ----------
    params : Params
        Parameters and initial state; ``params.f0`` is the torque at the start.
    tau_end : float
    agc_time : float
        The loop's time constant T (tau), > 0.
    a1_ref : float, optional
        The amplitude held; default the drive amplitude of the slow flow's steady state at rest
        (`gyroviz.core.sensor.rest_state`).
    rate : RateProfile, optional
        The input rate, as in `simulate`.
    every : int
        Drive periods between updates (>= 1).

    Raises
    ------
    ParameterError
        A bad option value.
    SimulationError
        The motion escaped or the step size collapsed.
    """
    if not isinstance(params, Params):
        raise ParameterError(f"params={params!r} is not allowed: a gyroviz Params is required")
    if isinstance(agc_time, bool) or not (isinstance(agc_time, (int, float)) and math.isfinite(agc_time)
                                          and agc_time > 0):
        raise ParameterError(f"agc_time={agc_time!r} is not allowed: a time constant > 0 (tau)")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ParameterError(f"every={every!r} is not allowed: a whole number of drive periods >= 1")
    if rate is not None and not isinstance(rate, RateProfile):
        raise ParameterError(f"rate={rate!r} is not allowed: a gyroviz RateProfile or None is required")
    if a1_ref is None:
        from gyroviz.core.sensor import rest_state

        x0 = rest_state(params)
        a1_ref = 2.0 * math.hypot(x0[0], x0[1])
    if not (math.isfinite(a1_ref) and a1_ref > 0):
        raise ParameterError(f"a1_ref={a1_ref!r} is not allowed: an amplitude > 0 (rad)")
    settings = SolverSettings(tau_end, model, samples_per_period, rtol, atol)
    check_fits_in_memory(params, settings)
    dtau = settings.dtau(params.drive_period)
    n = settings.samples(params.drive_period)
    N = samples_per_period
    code = rate_code(model, rate)
    packed = rate.packed if rate is not None else NO_RATE
    q = params.as_array()
    phi_b, theta_b = barriers(params)
    limits = np.array([math.sqrt(2) * phi_b, math.sqrt(2) * theta_b])
    out = np.empty((4, n))
    tau = np.arange(n) * dtau
    state = dop853.start(params.y0)
    stats = np.zeros(3, dtype=np.int64)
    dop853.prepare(code, notice=False)
    # one period's reference e^{-i p tau}: the grid puts N samples in each period
    ref = np.exp(-1j * params.p * tau[:N]) * (2.0 / N)
    piece = every * N
    span = every * params.drive_period
    f0 = params.f0
    updates, measured, torques = [], [], []
    f = np.empty(4)
    k = 0
    status = dop853.RUNNING
    while status == dop853.RUNNING:
        k_stop = min(k + piece, n)
        status = dop853.integrate(code, q, state, out, dtau, k_stop, float(rtol), float(atol), limits, stats,
                                  packed if rate is not None else None)
        k = int(state[2])
        if status != dop853.RUNNING or k >= n:
            break
        # the period just ended against e^{-i p tau} from its first sample: the phase that
        # start adds is dropped by the magnitude
        a1 = float(abs(np.dot(out[0, k - N:k], ref)))
        f0 = f0 * math.exp(span * (a1_ref - a1) / (a1_ref * agc_time))
        q[F0] = f0
        rhs_rate(code, state[0], state[3:7].copy(), q, packed, f)
        state[7:11] = f
        updates.append(float(state[0]))
        measured.append(a1)
        torques.append(f0)
    if status == dop853.ESCAPED:
        raise SimulationError(f"the motion escaped over the softening barrier at tau={state[0]:.6g} with the "
                              f"amplitude loop (f0={f0:.4g}); lower a1_ref or slow the loop (agc_time)")
    if status == dop853.STEP_TOO_SMALL:
        raise SimulationError(f"the step size collapsed at tau={state[0]:.6g} with the amplitude loop")
    solver = SolverStats(int(stats[0]), int(stats[1]), int(stats[2]), 0.0, float(rtol), float(atol))
    run = Run(tau[:k], out[0, :k], out[1, :k], out[2, :k], out[3, :k], params, model, samples_per_period, solver,
              settings, rate)
    return ControlledRun(run, np.array(updates), np.array(measured), np.array(torques), float(a1_ref),
                         float(agc_time))



def at_rest_steady(params: Params) -> Params:
    """`params` with the initial state on the slow flow's steady motion at rest
    (`gyroviz.core.sensor.rest_state`): phi = Re(Z1 e^{i p tau}), theta = Re(Z2 e^{i p tau}) at
    tau = 0, so a run starts settled instead of from rest (an amplitude loop would otherwise
    wind up while the drive builds up)."""
    from gyroviz.core.sensor import rest_state

    x0 = rest_state(params)
    z1, z2 = 2.0 * complex(x0[0], x0[1]), 2.0 * complex(x0[2], x0[3])
    return params.replace(phi0=z1.real, dphi0=(1j * params.p * z1).real, theta0=z2.real,
                          dtheta0=(1j * params.p * z2).real)
