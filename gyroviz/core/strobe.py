"""Stroboscopic sampling of a run: one pose per drive period at a slowly advancing phase.

The carrier (the drive frequency, kHz) is far too fast to watch at the pace that shows the
envelope (seconds). Sampling the motion once per drive period freezes the carrier; letting
the sampling instant slide forward by a fraction `advance` of a period each time makes the
carrier appear at ``advance * f_drive`` Hz of true time while the envelope keeps its true
pace. The instant in period k is::

    tau_k = (k + frac(k * advance)) * T,     T = 2 pi / p,

so every drive period [k T, (k + 1) T) holds exactly one instant. The state there is taken
from the run's uniform samples by cubic Hermite interpolation of (phi, dphi) and (theta,
dtheta), which is fourth-order accurate in the sample spacing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyroviz.errors import ParameterError


@dataclass(frozen=True)
class StrobeSamples:
    """The stroboscopic poses of a run.

    Attributes
    ----------
    tau : ndarray
        The sampling instants tau_k, one per drive period, increasing.
    period : ndarray
        The drive period index k of each instant.
    phi, theta : ndarray
        Drive and sense angles at tau_k (true scale).
    advance : float
        Fraction of a drive period the instant slides forward per period.
    apparent_hz : float
        Frequency (Hz of true time) at which a carrier at the drive frequency appears.
    """

    tau: np.ndarray
    period: np.ndarray
    phi: np.ndarray
    theta: np.ndarray
    advance: float
    apparent_hz: float

    def __len__(self) -> int:
        return len(self.tau)


def strobe_instants(tau0: float, tau_end: float, drive_period: float, advance: float) -> tuple[np.ndarray, np.ndarray]:
    """(tau_k, k): one instant in each drive period that lies whole or in part in [tau0, tau_end].

    Parameters
    ----------
    tau0, tau_end : float
        The span of the run.
    drive_period : float
        T = 2 pi / p.
    advance : float
        Fraction of a period (0 <= advance < 1) the instant slides forward each period.
    """
    if not (math.isfinite(drive_period) and drive_period > 0):
        raise ParameterError(f"drive_period={drive_period!r} is not allowed: a finite number > 0")
    if not (0.0 <= advance < 1.0):
        raise ParameterError(f"advance={advance!r} is not allowed: a fraction of a period, 0 <= advance < 1")
    k = np.arange(math.floor(tau0 / drive_period), math.floor(tau_end / drive_period) + 1, dtype=np.int64)
    # k * advance can be large: its fractional part from an exact integer product keeps precision
    tau = (k + np.mod(k * advance, 1.0)) * drive_period
    keep = (tau >= tau0) & (tau <= tau_end)
    return tau[keep], k[keep]


def thinned_instants(tau_end: float, drive_period: float, advance: float, budget: int) -> np.ndarray:
    """``strobe_instants(0, tau_end, ...)[0][::j]``, j = ceil(count / budget) (every instant
    within the budget), computed for the kept instants alone: a long run has millions."""
    if not (math.isfinite(drive_period) and drive_period > 0):
        raise ParameterError(f"drive_period={drive_period!r} is not allowed: a finite number > 0")
    last = math.floor(tau_end / drive_period)
    # every period before the last has its instant inside it; the last one's may lie past tau_end
    count = last + int((last + math.fmod(last * advance, 1.0)) * drive_period <= tau_end)
    k = np.arange(0, count, max(1, math.ceil(count / max(budget, 1))), dtype=np.int64)
    return (k + np.mod(k * advance, 1.0)) * drive_period


def hermite(tau: np.ndarray, y: np.ndarray, dy: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of samples y(tau) with slopes dy = dy/dtau at `at`.

    `tau` must increase; `at` must lie within [tau[0], tau[-1]].
    """
    tau, y, dy, at = (np.asarray(v, float) for v in (tau, y, dy, at))
    if len(tau) < 2:
        raise ParameterError(f"{len(tau)} samples are not allowed: Hermite interpolation needs at least 2")
    if len(at) and (at.min() < tau[0] or at.max() > tau[-1]):
        raise ParameterError(f"interpolation instants {at.min():g} ... {at.max():g} are not allowed: "
                             f"they must lie in the samples' span {tau[0]:g} ... {tau[-1]:g}")
    i = np.clip(np.searchsorted(tau, at, side="right") - 1, 0, len(tau) - 2)
    h = tau[i + 1] - tau[i]
    s = (at - tau[i]) / h
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * y[i] + (s3 - 2 * s2 + s) * h * dy[i]
            + (-2 * s3 + 3 * s2) * y[i + 1] + (s3 - s2) * h * dy[i + 1])


def advance_for(apparent_hz: float, drive_hz: float) -> float:
    """The per-period advance that shows a carrier at `drive_hz` at `apparent_hz` (both Hz of true time)."""
    if not (math.isfinite(apparent_hz) and apparent_hz >= 0):
        raise ParameterError(f"apparent carrier rate {apparent_hz!r} Hz is not allowed: a number >= 0")
    if not (math.isfinite(drive_hz) and drive_hz > 0):
        raise ParameterError(f"drive frequency {drive_hz!r} Hz is not allowed: a number > 0")
    advance = apparent_hz / drive_hz
    if advance >= 0.5:
        raise ParameterError(f"apparent carrier rate {apparent_hz:g} Hz is not allowed: it must stay below half "
                             f"the drive frequency ({0.5 * drive_hz:g} Hz), or the carrier seems to run backwards")
    return advance


def strobe(tau: np.ndarray, phi: np.ndarray, dphi: np.ndarray, theta: np.ndarray, dtheta: np.ndarray, *,
           drive_period: float, omega1: float, apparent_hz: float) -> StrobeSamples:
    """The stroboscopic poses of a trajectory sampled on `tau`.

    Parameters
    ----------
    tau, phi, dphi, theta, dtheta : ndarray
        The run (rates d/dtau).
    drive_period : float
        T = 2 pi / p (dimensionless).
    omega1 : float
        Drive natural frequency (rad/s): maps tau to seconds, t = tau / omega1.
    apparent_hz : float
        Rate (Hz of true time t) at which the carrier is to appear.

    Returns
    -------
    StrobeSamples
    """
    drive_hz = omega1 / drive_period
    advance = advance_for(apparent_hz, drive_hz)
    at, k = strobe_instants(float(tau[0]), float(tau[-1]), drive_period, advance)
    return StrobeSamples(at, k, hermite(tau, phi, dphi, at), hermite(tau, theta, dtheta, at), advance,
                         advance * drive_hz)
