"""Coherent (synchronous) demodulation of the sense angle against the drive.

Both angles are multiplied by the references 2 cos(p tau), -2 sin(p tau) (together
2 e^{-i p tau}) and low-pass filtered, which leaves their complex envelopes
Z1 ≈ a1 e^{-i Psi1} (drive) and Z2 ≈ a2 e^{-i Psi2} (sense). The sense is then referred to the
drive's own phase: S = Z2 conj(Z1) / |Z1| = a2 e^{-i (Psi2 - Psi1)}, what a demodulator locked to
the drive pick-off sees, and turned by the demodulation phase chi so that a small positive rate
gives a positive real S: the rate channel is Re(S e^{i chi}), the quadrature channel Im(S e^{i chi}).

The product of a real signal with e^{-i p tau} also holds a component at 2p. Averaging over
whole drive periods removes it only while the envelope stands still: when it changes, the
boxcar leaves a ripple at 2p of the size of the envelope's change over a period, and a trailing
average lags by half a period. `demodulate` therefore uses a Butterworth low-pass from
scipy.signal, run forward and backward (no phase lag), whose attenuation at 2p is of order
(2p / cutoff)^(2 order): far below round-off at the default cutoff. `method="boxcar"` is the
whole-period average, kept to show that error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from gyroviz.errors import ParameterError

METHODS = ("butterworth", "boxcar")
DEFAULT_CUTOFF = 0.02  # low-pass cutoff, as a fraction of the drive frequency p
ORDER = 4


@dataclass(frozen=True, eq=False)
class Demodulated:
    """The demodulated sensor channels over time.

    Attributes
    ----------
    tau : ndarray
        Sample times.
    Z1, Z2 : ndarray of complex
        Complex envelopes of phi and theta, a e^{-i Psi}.
    S : ndarray of complex
        The sense envelope referred to the drive's phase, turned by `chi`.
    rate, quadrature : ndarray
        Re S and Im S (rad of theta): the rate and quadrature channels.
    chi : float
        The demodulation phase used.
    method : str
    cutoff : float
        Low-pass cutoff (angular frequency per tau).
    """

    tau: np.ndarray
    Z1: np.ndarray
    Z2: np.ndarray
    S: np.ndarray
    rate: np.ndarray
    quadrature: np.ndarray
    chi: float
    method: str
    cutoff: float

    @property
    def a1(self) -> np.ndarray:
        return np.abs(self.Z1)

    @property
    def a2(self) -> np.ndarray:
        return np.abs(self.Z2)


def baseband(tau: np.ndarray, x: np.ndarray, p: float, *, method: str = "butterworth",
             cutoff: float | None = None, samples_per_period: int | None = None) -> np.ndarray:
    """The low-passed complex envelope of `x` ≈ a cos(p tau - Psi): a e^{-i Psi}.

    `tau` must be a uniform grid. `cutoff` is an angular frequency per tau (default 0.02 p);
    for `method="boxcar"` the window is one drive period (`samples_per_period` samples),
    trailing, as a running average over the last period would be.
    """
    if method not in METHODS:
        raise ParameterError(f"method={method!r} is not allowed; allowed: {', '.join(METHODS)}")
    tau = np.asarray(tau, dtype=float)
    x = np.asarray(x, dtype=float)
    if tau.size < 8 or tau.shape != x.shape:
        raise ParameterError("demodulation needs matching tau and signal arrays of at least 8 samples")
    dtau = float(tau[1] - tau[0])
    mixed = 2.0 * x * np.exp(-1j * p * tau)
    if method == "boxcar":
        n = samples_per_period or round(2 * math.pi / p / dtau)
        c = np.cumsum(np.concatenate([[0.0], mixed]))
        out = np.empty_like(mixed)
        out[n:] = (c[n + 1:] - c[1:-n]) / n
        out[:n] = c[1:n + 1] / np.arange(1, n + 1)  # the run's first period: what there is
        return out
    cutoff = DEFAULT_CUTOFF * p if cutoff is None else float(cutoff)
    nyquist = math.pi / dtau
    if not 0 < cutoff < nyquist:
        raise ParameterError(f"cutoff={cutoff!r} is not allowed: 0 < cutoff < {nyquist:.4g} (the Nyquist "
                             "frequency of the samples)")
    sos = signal.butter(ORDER, cutoff / nyquist, output="sos")
    return signal.sosfiltfilt(sos, mixed.real) + 1j * signal.sosfiltfilt(sos, mixed.imag)


def demodulate(tau, phi, theta, p: float, *, chi: float = 0.0, method: str = "butterworth",
               cutoff: float | None = None, samples_per_period: int | None = None) -> Demodulated:
    """Rate and quadrature channels of theta against the drive phi (see the module docstring).

    `chi` is the demodulation phase, from `gyroviz.core.sensor.calibrate` (0: the channels are
    the parts of theta in phase and in quadrature with the drive angle).
    """
    Z1 = baseband(tau, phi, p, method=method, cutoff=cutoff, samples_per_period=samples_per_period)
    Z2 = baseband(tau, theta, p, method=method, cutoff=cutoff, samples_per_period=samples_per_period)
    mag = np.abs(Z1)
    ref = np.where(mag > 0, np.conj(Z1) / np.where(mag > 0, mag, 1.0), 1.0)
    S = Z2 * ref * np.exp(1j * chi)
    used = DEFAULT_CUTOFF * p if cutoff is None else float(cutoff)
    return Demodulated(np.asarray(tau, dtype=float), Z1, Z2, S, S.real, S.imag, float(chi), method,
                       used if method == "butterworth" else p / 2)
