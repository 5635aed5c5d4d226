"""The modulation equations (docs/equations.md §5) in the complex rotating frame, for general j1..j4.

With phi ~ A1 e^{i p tau} + c.c., theta ~ A2 e^{i p tau} + c.c. and A_k = (a_k/2) e^{-i Psi_k}:

    A1' = -i s1 A1 - (3i/2) g1 |A1|^2 A1 - (i/2) h1 |A2|^2 A1 + (i/4) h2 A2^2 conj(A1)
          - (c1/2) A1 - (j2 omega_z/2) A2 - f0/4
    A2' = -i s2 A2 - (3i/2) alpha2 |A2|^2 A2 - i kappa |A1|^2 A2 + (i/2) kappa A1^2 conj(A2)
          - (c2/2) A2 - (j3 omega_z/2) A1

kappa = 1 - j3. The corrected equations have g1 = alpha1, h1 = h2 = j4; the paper's printed
(26)-(27) correspond to g1 = 0, h1 = 0, h2 = 2 j4 (kept only to show what their error does).
The detunings are s1 = sigma and s2 = sigma - (w^2 - 1)/2: the sense mode may be mistuned
(w = 1 + O(eps^2)). s2 is the rotating-frame detuning (p^2 - w^2)/(2p) of the linear sense
oscillator made linear in sigma about sigma = 0, where the two agree exactly; the first-order
sigma - (w - 1) misses (w - 1)^2/2, which at w = 1.01 puts a2 0.5 % off the full model (this form:
about 1e-6). Linear in sigma, it keeps continuation in sigma a shift of s1 and s2 alike. With
`refined=True` the O(omega_z^2) shifts of docs/equations.md §5 are added.

The state vector is real, x = [Re A1, Im A1, Re A2, Im A2]: it has no polar singularity at
a = 0, so a start from rest is an ordinary point.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gyroviz.core.params import Params
from gyroviz.errors import ParameterError

# layout of the packed coefficient vector
S1, S2, G1, AL2, H1, H2, C1, C2, K2, K3, KAP, F0 = range(12)
NQ = 12
EQUATIONS = ("corrected", "paper")


def coefficients(params: Params, sigma: float | None = None, *, equations: str = "corrected",
                 refined: bool = False) -> np.ndarray:
    """The packed coefficients of the modulation equations for `params` (at `sigma` if given)."""
    if equations not in EQUATIONS:
        raise ParameterError(f"equations={equations!r} is not allowed; allowed: {', '.join(EQUATIONS)}")
    p = params
    sig = p.sigma if sigma is None else float(sigma)
    wz = p.omega_z
    s1, s2 = sig, sig - 0.5 * (p.w * p.w - 1.0)   # see the module docstring
    if refined:
        s1 += wz * wz * (p.j2 * p.j3 / 8.0 - p.j1 / 2.0)
        s2 += wz * wz * (p.j2 * p.j3 / 8.0 - (1.0 - p.j3) / 2.0)
    q = np.zeros(NQ)
    q[S1], q[S2] = s1, s2
    q[AL2] = p.alpha2
    q[C1], q[C2] = p.c1, p.c2
    q[K2], q[K3] = p.j2 * wz, p.j3 * wz
    q[KAP] = 1.0 - p.j3
    q[F0] = p.f0
    if equations == "corrected":
        q[G1], q[H1], q[H2] = p.alpha1, p.j4, p.j4
    else:
        q[G1], q[H1], q[H2] = 0.0, 0.0, 2.0 * p.j4
    return q


def initial_amplitudes(params: Params) -> tuple[complex, complex]:
    """A1(0), A2(0) matching eq. (11): phi = A e^{ip tau} + c.c. and phi' = ip A e^{ip tau} + c.c.
    give phi(0) = 2 Re A, phi'(0) = -2 p Im A."""
    p = params.p
    return (complex(0.5 * params.phi0, -0.5 * params.dphi0 / p),
            complex(0.5 * params.theta0, -0.5 * params.dtheta0 / p))


@njit(cache=True)
def rhs(x, q, out):
    """dx/dtau of the slow flow, x = [Re A1, Im A1, Re A2, Im A2]."""
    A1 = complex(x[0], x[1])
    A2 = complex(x[2], x[3])
    r1 = x[0] * x[0] + x[1] * x[1]
    r2 = x[2] * x[2] + x[3] * x[3]
    d1 = (-1j * (q[S1] + 1.5 * q[G1] * r1 + 0.5 * q[H1] * r2) * A1 + 0.25j * q[H2] * A2 * A2 * A1.conjugate()
          - 0.5 * q[C1] * A1 - 0.5 * q[K2] * A2 - 0.25 * q[F0])
    d2 = (-1j * (q[S2] + 1.5 * q[AL2] * r2 + q[KAP] * r1) * A2 + 0.5j * q[KAP] * A1 * A1 * A2.conjugate()
          - 0.5 * q[C2] * A2 - 0.5 * q[K3] * A1)
    out[0] = d1.real
    out[1] = d1.imag
    out[2] = d2.real
    out[3] = d2.imag


@njit(cache=True)
def rhs_jac(x, q, f, J):
    """The slow flow f and its real Jacobian J at one state x."""
    rhs(x, q, f)
    A1 = complex(x[0], x[1])
    A2 = complex(x[2], x[3])
    r1 = x[0] * x[0] + x[1] * x[1]
    r2 = x[2] * x[2] + x[3] * x[3]
    kap = q[KAP]
    dA00 = -1j * (q[S1] + 3.0 * q[G1] * r1 + 0.5 * q[H1] * r2) - 0.5 * q[C1]
    dC00 = -1.5j * q[G1] * A1 * A1 + 0.25j * q[H2] * A2 * A2
    dA01 = -0.5j * q[H1] * A2.conjugate() * A1 + 0.5j * q[H2] * A2 * A1.conjugate() - 0.5 * q[K2]
    dC01 = -0.5j * q[H1] * A2 * A1
    dA11 = -1j * (q[S2] + 3.0 * q[AL2] * r2 + kap * r1) - 0.5 * q[C2]
    dC11 = -1.5j * q[AL2] * A2 * A2 + 0.5j * kap * A1 * A1
    dA10 = -1j * kap * A1.conjugate() * A2 + 1j * kap * A1 * A2.conjugate() - 0.5 * q[K3]
    dC10 = -1j * kap * A1 * A2
    blocks = ((0, 0, dA00, dC00), (0, 1, dA01, dC01), (1, 0, dA10, dC10), (1, 1, dA11, dC11))
    for k, j, a, c in blocks:
        dX = a + c
        dY = 1j * (a - c)
        J[2 * k, 2 * j] = dX.real
        J[2 * k + 1, 2 * j] = dX.imag
        J[2 * k, 2 * j + 1] = dY.real
        J[2 * k + 1, 2 * j + 1] = dY.imag


# ---- many states at once (steady states, stability, residuals) ---------------------------

def _rows(x, q):
    """x (..., 4) and q (12,) or (..., 12) as contiguous rows (n, 4), (n, 12), and the shape."""
    x = np.asarray(x, dtype=float)
    q = np.asarray(q, dtype=float)
    shape = np.broadcast_shapes(x.shape[:-1], q.shape[:-1])
    xr = np.ascontiguousarray(np.broadcast_to(x, shape + (4,)).reshape(-1, 4))
    qr = np.ascontiguousarray(np.broadcast_to(q, shape + (NQ,)).reshape(-1, NQ))
    return xr, qr, shape


@njit(cache=True)
def _rhs_jac_rows(x, q, f, J):
    for r in range(x.shape[0]):
        rhs_jac(x[r], q[r], f[r], J[r])


def _field_and_jacobian(x, q):
    xr, qr, shape = _rows(x, q)
    f = np.empty_like(xr)
    J = np.empty((len(xr), 4, 4))
    _rhs_jac_rows(xr, qr, f, J)
    return f.reshape(shape + (4,)), J.reshape(shape + (4, 4))


def field_real(x, q):
    """The slow flow at states x (..., 4) = [Re A1, Im A1, Re A2, Im A2], coefficients q (12,)
    or (..., 12)."""
    return _field_and_jacobian(x, q)[0]


def jacobian(x, q):
    """Real 4x4 Jacobian of the slow flow at states x (..., 4)."""
    return _field_and_jacobian(x, q)[1]


def polar(x):
    """(a1, a2, Psi1, Psi2) of states x (..., 4): A_k = (a_k/2) e^{-i Psi_k}."""
    x = np.asarray(x, dtype=float)
    A1 = x[..., 0] + 1j * x[..., 1]
    A2 = x[..., 2] + 1j * x[..., 3]
    return 2 * np.abs(A1), 2 * np.abs(A2), -np.angle(A1), -np.angle(A2)


def from_polar(a1, a2, Psi1, Psi2):
    """States x (..., 4) from amplitudes and phases."""
    A1 = 0.5 * np.asarray(a1) * np.exp(-1j * np.asarray(Psi1))
    A2 = 0.5 * np.asarray(a2) * np.exp(-1j * np.asarray(Psi2))
    return np.stack([A1.real, A1.imag, A2.real, A2.imag], axis=-1)


def amplitude_scale(params: Params) -> float:
    """A typical steady amplitude |A| (not a), for scaling: the smaller of half the linear
    resonant |A| = f0/(2 c) and (f0/alpha)^(1/3), where the Duffing shift matches the forcing."""
    f0 = max(params.f0, 1e-300)
    c = max(params.c1, params.c2, abs(params.omega_z), 1e-300)
    alpha = max(abs(params.alpha1), abs(params.alpha2))
    lin = 0.25 * f0 / c
    nonlin = (f0 / alpha) ** (1.0 / 3.0) if alpha > 0 else math.inf
    return min(lin, nonlin)
