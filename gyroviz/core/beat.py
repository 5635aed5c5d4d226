"""The drive <-> sense beat of a run: measured from its envelope, predicted by the normal modes.

The run's envelope is the peak |phi|, |theta| over each drive period. Its maxima are found by
a zigzag filter (a rise and a fall by more than 5 % of its range each), and each is refined
as the vertex of a least-squares parabola, so the per-period ripple of a sampled sine does not
move it. The measured beat period is the median spacing of the maxima of a1; the prediction
is 2 pi / omega_z, the difference of the linear normal-mode frequencies
sqrt(1 + omega_z^2/4) +- omega_z/2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from gyroviz.core.params import Params
from gyroviz.core.periods import by_period, whole_periods

if TYPE_CHECKING:
    from gyroviz.core.simulate import Run


@dataclass(frozen=True)
class Beat:
    """Drive <-> sense energy exchange seen in the envelope a1(tau).

    Attributes
    ----------
    measured_tau : float
        Median spacing of successive maxima of a1 (nan if fewer than two clear maxima).
    predicted_tau : float
        2 pi / omega_z (inf without rotation).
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
        """The measured beat period in seconds."""
        return self.measured_tau / self.omega1

    @property
    def predicted_s(self) -> float:
        """The predicted beat period in seconds."""
        return self.predicted_tau / self.omega1


def peak_envelope(run: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tau at mid-period, max |phi|, max |theta|) over each whole drive period of a run."""
    spp = run.samples_per_period
    m = whole_periods(len(run), spp)
    if m < 1:
        return np.empty(0), np.empty(0), np.empty(0)
    return (by_period(run.tau, spp, m)[:, spp // 2], np.abs(by_period(run.phi, spp, m)).max(axis=1),
            np.abs(by_period(run.theta, spp, m)).max(axis=1))


def measure_beat(tau: np.ndarray, a1: np.ndarray, a2: np.ndarray, params: Params) -> Beat:
    """The beat of an envelope: per-period a1, a2 on a uniform tau grid (`peak_envelope`)."""
    peaks = maxima(np.asarray(tau, float), np.asarray(a1, float))
    measured = float(np.median(np.diff(peaks))) if len(peaks) >= 2 else math.nan
    predicted = 2 * math.pi / params.omega_z if params.omega_z else math.inf
    return Beat(measured, predicted, len(maxima(np.asarray(tau, float), np.asarray(a2, float))),
                params.omega1)


def run_beat(run: Run) -> Beat:
    """`measure_beat` of a run's own peak envelope."""
    return measure_beat(*peak_envelope(run), run.params)


def maxima(tau: np.ndarray, a: np.ndarray, drop: float = 0.05) -> np.ndarray:
    """tau of the clear maxima of `a`: each rises and then falls by more than `drop` times the
    range of `a` (so ripple and noise do not count), refined by a parabola."""
    if len(a) < 3 or not np.ptp(a) > 0:
        return np.empty(0)
    a = np.ascontiguousarray(a, dtype=float)
    return _refine(tau, a, _zigzag(a, drop * float(np.ptp(a))))


@njit(cache=True, nogil=True)
def _zigzag(a, delta):
    """Indices of the maxima of `a` that a rise and then a fall by more than `delta` isolate
    (compiled: a long run's envelope has a row per drive period, millions of them)."""
    peaks = np.empty(a.size, np.int64)
    count = 0
    rising = False
    lo = hi = a[0]
    ihi = 0
    for i in range(a.size):
        v = a[i]
        if v > hi:
            hi, ihi = v, i
        lo = min(lo, v)
        if not rising and v - lo > delta:
            rising, hi, ihi = True, v, i
        elif rising and hi - v > delta:
            peaks[count] = ihi
            count += 1
            rising, lo = False, v
    return peaks[:count]


def _refine(tau: np.ndarray, a: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """Each maximum as the vertex of a least-squares parabola over +-15 % of the peak spacing."""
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
