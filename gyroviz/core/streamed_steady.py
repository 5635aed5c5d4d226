"""The end state of a run computed while it streams: `SteadyStream`.

`Run.end_state` needs the whole run: the per-period harmonic envelope over all of it (for the
settling time, the drift and the peaks) and the samples of the last drive periods (for the
fit). Both can be had block by block: the envelope is one row per drive period, each row
computed from that period's samples alone, and the fit needs only a tail of the samples. A
`SteadyStream` sits in the callback chain of a streamed `simulate` (``keep=False``), keeps
the envelope rows and the tail, and gives the same `SteadyState` as the in-memory run, value
for value (`gyroviz.core.period_projection` does the arithmetic in both cases, from one phase
table of the run's first period).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from gyroviz.core.periods import whole_periods
from gyroviz.core.steady import HarmonicEnvelope, SteadyState, state_from

END_PERIODS = 200  # drive periods of the end-state fit (`Run.end_state`)


class SteadyStream:
    """``callback(start, stop, tau, y)`` of a streamed run that keeps what its end state needs.

    Parameters
    ----------
    p : float
        Drive frequency (the grid has `samples_per_period` samples per 2 pi / p).
    samples_per_period : int
    periods : int
        Drive periods of the end-state fit (at most; fewer for a shorter run).
    then : callable, optional
        The callback it wraps (a recorder's ``on_samples``): called first, its return value
        (the release mark of a streamed run) is returned.
    """

    def __init__(self, p: float, samples_per_period: int, *, periods: int = END_PERIODS,
                 then: Callable | None = None) -> None:
        self.p = float(p)
        self.spp = int(samples_per_period)
        self.periods = int(periods)
        self._then = then
        self._keep = max(self.periods * self.spp, self.spp)  # the fit's tail; a partial period fits in it
        self._tau = np.empty(0)
        self._phi = np.empty(0)
        self._theta = np.empty(0)
        self._first = 0          # sample index of self._tau[0]
        self._rows = 0           # drive periods whose envelope row is computed
        self._table: tuple[np.ndarray, np.ndarray] | None = None  # `period_projection.phase_table`
        # a1, a2, Psi1, Psi2 and the middle time per period, allocated at the first call for
        # the run's length (the callback gets the whole grid), so that none is copied later
        self._env = np.empty((5, 0))
        self.samples = 0

    def __call__(self, start: int, stop: int, tau: np.ndarray, y: np.ndarray):
        mark = self._then(start, stop, tau, y) if self._then is not None else None
        if self._env.shape[1] < len(tau) // self.spp:  # the first call (np.empty commits no memory yet)
            grown = np.empty((5, len(tau) // self.spp))
            grown[:, :self._rows] = self._env[:, :self._rows]
            self._env = grown
        self._tau = np.concatenate([self._tau, tau[start:stop]])
        self._phi = np.concatenate([self._phi, y[0, start:stop]])
        self._theta = np.concatenate([self._theta, y[2, start:stop]])
        self.samples = stop
        n = self.spp
        full = stop // n  # periods whose samples are all here (the closing sample decides later)
        if full > self._rows:
            from gyroviz.core import period_projection  # numba: not on `import gyroviz`

            i0 = self._rows * n - self._first
            if self._table is None:  # the run's first period, as `harmonic_envelope` takes it
                self._table = period_projection.phase_table(self._tau, self.p, n)
            c, s = self._table
            rows = np.empty((4, full - self._rows))
            period_projection.project(self._tau[i0:], self._phi[i0:], self._theta[i0:], self.p, c, s,
                                      full - self._rows, rows)
            self._env[:4, self._rows:full] = rows
            self._env[4, self._rows:full] = self._tau[i0:i0 + (full - self._rows) * n:n] + 0.5 * (2.0 * math.pi / self.p)
            self._rows = full
        drop = max(len(self._tau) - self._keep, 0)
        drop = min(drop, self._rows * n - self._first)  # never a sample of a period still to be done
        if drop > 0:
            self._tau, self._phi, self._theta = self._tau[drop:], self._phi[drop:], self._theta[drop:]
            self._first += drop
        return mark

    def envelope(self) -> HarmonicEnvelope:
        """`Run.envelope()` of the samples seen."""
        m = whole_periods(self.samples, self.spp)
        e = self._env[:, :min(m, self._rows)]
        return HarmonicEnvelope(e[4], e[0], e[1], e[2], e[3])

    def end_state(self, drive_period: float, tolerance: float = 0.01) -> SteadyState | None:
        """`Run.end_state()` of the samples seen: the fit over the last `periods` drive periods
        (as many whole ones as there are), None for a run shorter than one period."""
        if self.samples < 1:
            return None
        span = float(self._tau[-1]) - 0.0  # a streamed run starts at tau = 0
        available = int(span / drive_period * (1 + 1e-9))
        if available < 1:
            return None
        periods = min(self.periods, available)
        count = periods * self.spp
        if count > len(self._tau):
            raise RuntimeError(f"{count} tail samples needed, {len(self._tau)} kept")  # a bug, not an input
        return state_from(self._tau[-count:], self._phi[-count:], self._theta[-count:], self.p, self.envelope(),
                          periods, tolerance)
