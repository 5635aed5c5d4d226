"""The analytic solution (30)-(31) checked against a run, one drive period at a time.

Over each checked drive period: the largest |Delta1|, |Delta2| left when (30)-(31) are put into
the cubic equations (9)-(10), and the largest distance |phi_(30) - phi|, |theta_(31) - theta|
from the run. Both oscillate at the drive frequency and its harmonics, so their per-period
maximum is their envelope: what a plot of a long run can show. Evaluating (30)-(31) costs
about 2 us a sample, so only every k-th period is checked (each one whole) within a budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyroviz.core.analytic import analytic_solution


@dataclass(frozen=True, eq=False)
class PeriodCheck:
    """Per-period maxima of the residuals and of the error of (30)-(31), on checked periods.

    Attributes
    ----------
    sample : ndarray of int
        Run sample index at the middle of each checked period.
    tau : ndarray
        run.tau at `sample`.
    delta1, delta2 : ndarray
        max |Delta1|, max |Delta2| over the period (eqs. 9, 10).
    error_phi, error_theta : ndarray
        max |phi_(30) - phi|, max |theta_(31) - theta| over the period (rad).
    every : int
        Every `every`-th drive period was checked (1 = all).
    """

    sample: np.ndarray
    tau: np.ndarray
    delta1: np.ndarray
    delta2: np.ndarray
    error_phi: np.ndarray
    error_theta: np.ndarray
    every: int

    def __len__(self) -> int:
        return len(self.sample)

    def __repr__(self) -> str:
        return (f"PeriodCheck({len(self)} periods, every {self.every}; max |Delta1| {_max(self.delta1):.3g}, "
                f"max |phi_(30) - phi| {_max(self.error_phi):.3g} rad)")


def _max(x: np.ndarray) -> float:
    return float(np.max(x)) if len(x) else math.nan


def period_check(run, envelope, *, budget: int = 50_000) -> PeriodCheck | None:
    """Check eqs. (30)-(31) from `envelope` against `run` over whole drive periods.

    Parameters
    ----------
    run : gyroviz.Run
    envelope : gyroviz.core.slowflow.Envelope
        The slow flow the analytic solution is built from.
    budget : int
        At most about this many samples are evaluated: every k-th period, k = ceil(samples / budget).

    Returns
    -------
    PeriodCheck, or None when the run holds no whole drive period.
    """
    spp = run.samples_per_period
    periods = (len(run) - 1) // spp
    if periods < 1 or envelope is None:
        return None
    every = max(1, math.ceil(periods * spp / max(budget, spp)))
    idx = (np.arange(0, periods, every) * spp)[:, None] + np.arange(spp)
    flat = idx.ravel()
    sol = analytic_solution(envelope, tau=run.tau[flat])
    d1, d2 = (np.abs(d).reshape(idx.shape).max(axis=1) for d in sol.residuals())
    e_phi = np.abs(sol.phi - run.phi[flat]).reshape(idx.shape).max(axis=1)
    e_theta = np.abs(sol.theta - run.theta[flat]).reshape(idx.shape).max(axis=1)
    mid = idx[:, spp // 2]
    return PeriodCheck(mid, run.tau[mid], d1, d2, e_phi, e_theta, every)
