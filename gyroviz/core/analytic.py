"""The multiple-scales solution (30)-(31), corrected, its residuals and its error.

See docs/equations.md §5 and docs/errata.md (E16, E20).

    phi   = a1 cos(tau + psi1) - (alpha1/32) a1^3 cos 3(tau + psi1) - (3 j4/64) a1 a2^2 cos(3 tau + psi1 + 2 psi2)
    theta = a2 cos(tau + psi2) - (alpha2/32) a2^3 cos 3(tau + psi2) + ((1 - j3)/32) a1^2 a2 cos(3 tau + 2 psi1 + psi2)

(the paper prints -j4/32 for the 3 j4/64 term, docs/errata.md E16). With A_k = (a_k/2) e^{-i Psi_k} and
E = e^{i p tau}, a_k e^{i(tau + psi_k)} = 2 A_k E, so phi = Re[2 A1 E + P3 E^3] with P3 a cubic
in A1, A2. The derivatives are exact: A' is the slow flow itself and A'' = J A'.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from gyroviz.core import modulation as mod
from gyroviz.core.params import Params
from gyroviz.core.slowflow import Envelope, slow_flow
from gyroviz.errors import ParameterError

if TYPE_CHECKING:
    from gyroviz.core.simulate import Run


class Jet:
    """A complex signal with its first two derivatives; products follow Leibniz's rule."""

    __slots__ = ("d", "dd", "v")

    def __init__(self, v, d, dd):
        self.v, self.d, self.dd = v, d, dd

    def __mul__(self, o: Jet) -> Jet:
        return Jet(self.v * o.v, self.d * o.v + self.v * o.d, self.dd * o.v + 2 * self.d * o.d + self.v * o.dd)

    def __add__(self, o: Jet) -> Jet:
        return Jet(self.v + o.v, self.d + o.d, self.dd + o.dd)

    def scale(self, c) -> Jet:
        return Jet(c * self.v, c * self.d, c * self.dd)

    def real(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.v.real, self.d.real, self.dd.real


@dataclass(frozen=True, eq=False)
class AnalyticSolution:
    """phi, theta of eqs. (30)-(31) and their exact derivatives d/dtau, d2/dtau2.

    Unpacks as ``phi, theta = analytic_solution(envelope)``.
    """

    tau: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    ddphi: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    params: Params
    equations: str

    def __iter__(self):
        return iter((self.phi, self.theta))

    def residuals(self) -> Residuals:
        """Delta1, Delta2 of this solution in the cubic equations (9)-(10), corrected."""
        return residuals(self.params, self.tau, (self.phi, self.dphi, self.ddphi),
                         (self.theta, self.dtheta, self.ddtheta))


@dataclass(frozen=True, eq=False)
class Residuals:
    """What is left over when phi, theta are substituted into eqs. (9)-(10) (Fig. 4)."""

    tau: np.ndarray
    Delta1: np.ndarray
    Delta2: np.ndarray

    def __iter__(self):
        return iter((self.Delta1, self.Delta2))


@dataclass(frozen=True, eq=False)
class SolutionError:
    """Analytic minus numerical solution at the Run's samples (docs/errata.md, E20).

    `max_phi`, `max_theta` are the largest absolute errors after `skip` tau, and `rel_phi`,
    `rel_theta` the same divided by the largest |phi|, |theta| of the Run there.
    """

    tau: np.ndarray
    phi: np.ndarray
    theta: np.ndarray
    max_phi: float
    max_theta: float
    rel_phi: float
    rel_theta: float


def analytic_solution(envelope: Envelope, tau: ArrayLike | None = None, *, harmonics: str | None = None) -> AnalyticSolution:
    """Eqs. (30)-(31) (corrected third harmonics) on `tau`, default the envelope's samples.

    At other times the slow flow is integrated again from the same parameters (exact and
    cheap, rather than interpolated). `harmonics` = "corrected" (-3 j4/64) or "paper"
    (the printed -j4/32); by default it follows the envelope's `equations`.
    """
    harmonics = envelope.equations if harmonics is None else harmonics
    if harmonics not in mod.EQUATIONS:
        raise ParameterError(f"harmonics={harmonics!r} is not allowed; allowed: {', '.join(mod.EQUATIONS)}")
    params = envelope.params
    if tau is None:
        tau = envelope.tau
        x = envelope.state
    else:
        tau = np.asarray(tau, dtype=float)
        tol: dict[str, Any] = {"rtol": envelope.stats.rtol, "atol": envelope.stats.atol} if envelope.stats else {}
        x = slow_flow(params, tau=tau, equations=envelope.equations, refined=envelope.refined, **tol).state
    q = mod.coefficients(params, equations=envelope.equations, refined=envelope.refined)
    dx = mod.field_real(x, q)
    ddx = np.einsum("nij,nj->ni", mod.jacobian(x, q), dx)
    A1 = Jet(x[:, 0] + 1j * x[:, 1], dx[:, 0] + 1j * dx[:, 1], ddx[:, 0] + 1j * ddx[:, 1])
    A2 = Jet(x[:, 2] + 1j * x[:, 3], dx[:, 2] + 1j * dx[:, 3], ddx[:, 2] + 1j * ddx[:, 3])
    pw = params.p
    E1 = np.exp(1j * pw * tau)
    E = Jet(E1, 1j * pw * E1, -(pw**2) * E1)
    E3 = Jet(E1**3, 3j * pw * E1**3, -9 * pw**2 * E1**3)
    j4_coef = (3.0 / 8.0) if harmonics == "corrected" else (1.0 / 4.0)
    P3 = (A1 * A1 * A1).scale(-params.alpha1 / 4) + (A1 * A2 * A2).scale(-j4_coef * params.j4)
    Q3 = (A2 * A2 * A2).scale(-params.alpha2 / 4) + (A1 * A1 * A2).scale((1 - params.j3) / 4)
    phi = (A1 * E).scale(2.0) + P3 * E3
    theta = (A2 * E).scale(2.0) + Q3 * E3
    return AnalyticSolution(tau, *phi.real(), *theta.real(), params, envelope.equations)


def residuals(params: Params, tau: ArrayLike, phi: Any, theta: Any) -> Residuals:
    """Substitute phi, theta into the cubic equations (9)-(10) as corrected (docs/equations.md §4).

    Parameters
    ----------
    params : Params
    tau : ndarray
    phi, theta : tuple of ndarray
        (x, dx/dtau, d2x/dtau2) of each coordinate.

    Returns
    -------
    Residuals
        Delta1 (left minus right side of eq. 9) and Delta2 (of eq. 10).
    """
    p = params
    f, df, ddf = (np.asarray(a, dtype=float) for a in phi)
    t, dt, ddt = (np.asarray(a, dtype=float) for a in theta)
    wz = p.omega_z
    d1 = (ddf + (1 + p.j1 * wz**2) * f - p.alpha1 * f**3 + p.c1 * df + p.j2 * wz * dt
          + p.j4 * t * dt * df + 0.5 * p.j4 * t**2 * ddf - p.f0 * np.sin(p.p * np.asarray(tau)))
    d2 = (ddt + (p.w**2 + (1 - p.j3) * wz**2) * t - p.alpha2 * t**3 + p.c2 * dt + p.j3 * wz * df
          + (p.j3 - 1) * t * df**2)
    return Residuals(np.asarray(tau), d1, d2)


def solution_error(run: Run, solution: AnalyticSolution | None = None, *, skip: float = 0.0) -> SolutionError:
    """Error of the analytic solution against a numerical `Run` at its samples (docs/errata.md, E20).

    A small residual does not by itself make a solution accurate; this measures the distance.
    `skip` leaves the first `skip` tau out of the maxima.
    """
    if solution is None:
        solution = analytic_solution(slow_flow(run.params, tau=run.tau), run.tau)
    ephi = solution.phi - run.phi
    eth = solution.theta - run.theta
    sel = run.tau >= skip
    mp, mt = float(np.max(np.abs(ephi[sel]))), float(np.max(np.abs(eth[sel])))
    return SolutionError(run.tau, ephi, eth, mp, mt, mp / float(np.max(np.abs(run.phi[sel]))),
                         mt / float(np.max(np.abs(run.theta[sel]))))
