"""Equations of motion (the exact Lagrangian equations and their cubic truncation) and the energies.

State y = [phi, phi', theta, theta'] (' = d/dtau). The packed parameter vector `q` has the
layout of `gyroviz.core.params.RHS_FIELDS`. The model codes from `rate_code` are the same
equations with a time-varying rate omega_z(tau) read from a packed profile `r`
(`gyroviz.core.rate`), including the Euler torque of d omega_z / d tau; with a constant profile
they give the constant-rate models' numbers bit for bit. The right-hand sides are numba-compiled scalar
code, since they are evaluated tens of millions of times per run. numba's cache of the
integrator watches only gyroviz/core/dop853.py: after an edit here, touch that file so that
the integrator is compiled again.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit

from gyroviz.core.rate import KINDS, NO_STEP, rate_at_stage

EXACT, CUBIC = 0, 1
# Codes >= VARYING: omega_z follows a profile, code = model + VARYING + 2 * kind (kinds of
# gyroviz.core.rate), each with an integrator of its own, so the constant-rate ones keep
# their code unchanged and a profile's kind costs no dispatch.
VARYING = 2
MODELS = {"exact": EXACT, "cubic": CUBIC}
NO_RATE = np.zeros(2)  # a constant profile 0, never read by the constant-rate models

OMEGA_Z, F0, C1, C2, ALPHA1, ALPHA2, J1, J2, J3, J4, W, P = range(12)


@njit(cache=True)
def rhs_scalar(model: int, tau: float, phi: float, dphi: float, th: float, dth: float, q, rate):
    """(phi', phi'', theta', theta'') of the `model` at state (phi, dphi, th, dth).

    `q` is the packed parameter vector or a tuple of its values; `rate` the input rate and its
    derivative (omega_z, d omega_z / d tau) at tau (`rate.rate_at_stage`), read only by the
    codes of `rate_code` (which then ignore q[OMEGA_Z]). Scalars in and out, so that inlined
    into the integrator the whole state stays in registers.
    """
    varying = model >= VARYING
    if varying:
        wz, dwz = rate
        model = model % 2
    else:
        wz, dwz = q[OMEGA_Z], 0.0
    j1, j2, j3, j4 = q[J1], q[J2], q[J3], q[J4]
    force = q[F0] * math.sin(q[P] * tau)
    w2 = q[W] * q[W]
    if model == EXACT:
        s2, c2 = math.sin(2.0 * th), math.cos(2.0 * th)
        sth2 = 0.5 * (1.0 - c2)  # sin^2(theta)
        sp, cp = math.sin(phi), math.cos(phi)
        m11 = 1.0 + 0.5 * j4 * sth2
        num = (force - 0.5 * j4 * s2 * dth * dphi - wz * cp * dth * (j2 - j4 * sth2)
               - wz * wz * sp * cp * (j1 - 0.5 * j4 * sth2)
               - phi + q[ALPHA1] * phi * phi * phi - q[C1] * dphi)
        k = 1.0 - j3
        ddth = (-wz * cp * dphi * (1.0 - k * c2) + 0.5 * k * s2 * dphi * dphi
                - 0.5 * k * s2 * cp * cp * wz * wz
                - w2 * th + q[ALPHA2] * th * th * th - q[C2] * dth)
        if varying:  # the Euler torque; last, so that with dwz = 0 the sums are unchanged
            num = num - 0.25 * j4 * s2 * cp * dwz
            ddth = ddth - sp * dwz
        ddphi = num / m11
    else:
        # theta'' carries no phi'' term, so eq. (10) is solved first and then eq. (9).
        ddth = (-(w2 + (1.0 - j3) * wz * wz) * th + q[ALPHA2] * th * th * th - q[C2] * dth
                - j3 * wz * dphi - (j3 - 1.0) * th * dphi * dphi)
        num = (force - (1.0 + j1 * wz * wz) * phi + q[ALPHA1] * phi * phi * phi - q[C1] * dphi
               - j2 * wz * dth - j4 * th * dth * dphi)
        if varying:
            num = num - 0.5 * j4 * th * dwz
            ddth = ddth - phi * dwz
        ddphi = num / (1.0 + 0.5 * j4 * th * th)
    return dphi, ddphi, dth, ddth


def rate_code(model: str, rate) -> int:
    """The model code of `model` ("exact" or "cubic") with the profile `rate` (or None)."""
    return MODELS[model] + (0 if rate is None else VARYING + 2 * KINDS[rate.kind])


@njit(cache=True)
def rhs(model: int, tau: float, y: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """dy/dtau of the `model` (EXACT or CUBIC) into `out`."""
    out[0], out[1], out[2], out[3] = rhs_scalar(model, tau, y[0], y[1], y[2], y[3], q, (0.0, 0.0))


@njit(cache=True)
def rhs_rate(model: int, tau: float, y: np.ndarray, q: np.ndarray, r: np.ndarray, out: np.ndarray) -> None:
    """dy/dtau of the `model` (any code; from `rate_code` with the packed profile `r`) into `out`."""
    rate = rate_at_stage((model - VARYING) // 2, tau, r, NO_STEP)
    out[0], out[1], out[2], out[3] = rhs_scalar(model, tau, y[0], y[1], y[2], y[3], q, rate)


def rhs_python(model: str, params, rate=None) -> Callable[[float, np.ndarray], np.ndarray]:
    """A plain-Python `f(tau, y)` of the same equations, for scipy and for checks; with a
    `RateProfile` `rate`, the time-varying equations."""
    q = params.as_array()
    code = rate_code(model, rate)
    r = rate.packed if rate is not None else NO_RATE
    out = np.empty(4)

    def f(tau: float, y: np.ndarray) -> np.ndarray:
        rhs_rate(code, tau, y, q, r, out)
        return out.copy()

    return f


ENERGY_NAMES = ("kin_drive", "pot_drive", "kin_sense", "pot_sense", "total", "jacobi")


def energies(model: str, params, phi, dphi, theta, dtheta, *, block: int = 1 << 16) -> dict[str, np.ndarray]:
    """Kinetic and potential energy of each mode, in units of I0 omega1^2, and the Jacobi integral.

    Drive: T1 = (1 + j4/2 s(theta)) phi'^2 / 2, V1 = phi^2/2 - alpha1 phi^4/4.
    Sense: T2 = mu theta'^2 / 2, V2 = mu (w^2 theta^2/2 - alpha2 theta^4/4), mu = Jy/I0.
    s(theta) = sin^2 theta (exact) or theta^2 (cubic). `total` = T1 + V1 + T2 + V2.

    `jacobi` is T_2 - T_0 + V of the Lagrangian in the substrate frame: the quantity conserved
    without damping and drive even when omega_z != 0 (the gyroscopic terms, linear in the rates,
    do no work). T_0 is the centrifugal part, -omega_z^2/2 cos^2 phi (j1 - j4/2 sin^2 theta) for
    `exact` and the omega_z^2 stiffness terms of the cubic equations for `cubic` (constant parts dropped).
    """
    phi, dphi, theta, dtheta = (np.asarray(a, dtype=float) for a in (phi, dphi, theta, dtheta))
    out = {name: np.empty(phi.shape) for name in ENERGY_NAMES}
    # In blocks, so the temporaries stay in cache and in memory already mapped: fresh pages
    # for full-length temporaries cost more than the arithmetic on a 10^6-sample run.
    flat = [a.reshape(-1) for a in (phi, dphi, theta, dtheta)]
    for start in range(0, max(flat[0].size, 1), block):
        part = _energies(model, params, *(a[start:start + block] for a in flat))
        for name in ENERGY_NAMES:
            out[name].reshape(-1)[start:start + block] = part[name]
    return out


def _energies(model, p, phi, dphi, theta, dtheta):
    mu = p.mu
    # Powers by multiplication: numpy's x**4 calls pow(), ten times slower here.
    phi2, theta2 = phi * phi, theta * theta
    s = np.sin(theta) ** 2 if model == "exact" else theta2
    kin_drive = 0.5 * (1.0 + 0.5 * p.j4 * s) * (dphi * dphi)
    pot_drive = phi2 * (0.5 - 0.25 * p.alpha1 * phi2)
    kin_sense = 0.5 * mu * (dtheta * dtheta)
    pot_sense = mu * theta2 * (0.5 * p.w**2 - 0.25 * p.alpha2 * theta2)
    total = kin_drive + pot_drive + kin_sense + pot_sense
    wz2 = p.omega_z**2
    if model == "exact":
        centrifugal = 0.5 * wz2 * np.cos(phi) ** 2 * (p.j1 - 0.5 * p.j4 * s)
        jacobi = total - centrifugal
    else:
        jacobi = total + wz2 * (0.5 * p.j1 * phi2 + 0.5 * mu * (1.0 - p.j3) * theta2)
    return {
        "kin_drive": kin_drive, "pot_drive": pot_drive,
        "kin_sense": kin_sense, "pot_sense": pot_sense,
        "total": total, "jacobi": jacobi,
    }


def barriers(params) -> tuple[float, float]:
    """Angles of the tops of the softening potential wells, (phi_b, theta_b); inf if none.

    V1 = phi^2/2 - alpha1 phi^4/4 peaks at phi_b = 1/sqrt(alpha1), V2 at theta_b = w/sqrt(alpha2).
    """
    phi_b = 1.0 / math.sqrt(params.alpha1) if params.alpha1 > 0 else math.inf
    theta_b = params.w / math.sqrt(params.alpha2) if params.alpha2 > 0 else math.inf
    return phi_b, theta_b
