"""Parallel-plate electrodes under the tilting gimbal and plate: springs and drive torque.

A fixed electrode of area A lies a gap g below a surface that tilts by phi about x and theta
about y, so the local gap is g + y phi - x theta. At constant voltage V the electrostatic
potential is -C V^2 / 2 with C = eps0 int dA / (g + u), u = y phi - x theta. For electrode sets
that are mirror-symmetric in x and y the odd powers of u cancel and, to fourth order,

    V_e = -(eps0 V^2 / 2 g^3) int u^2 dA - (eps0 V^2 / 2 g^5) int u^4 dA.

Against V = k phi^2 / 2 - k' phi^4 / 4 (eq. 5) this is a *softening* linear spring
k_e = eps0 V^2 int y^2 dA / g^3 and a cubic k'_e = 2 eps0 V^2 int y^4 dA / g^5 (x for theta),
which is where the device's k12 and k22 come from. The mixed term -(3 eps0 V^2/g^5) phi^2
theta^2 int x^2 y^2 dA has no place in eq. (5) and is reported but left out.
"""

from __future__ import annotations

from dataclasses import dataclass

from gyroviz.geometry.materials import EPSILON_0


@dataclass(frozen=True)
class Rect:
    """An axis-aligned electrode [x1, x2] x [y1, y2] in m, in the substrate plane."""

    x1: float
    x2: float
    y1: float
    y2: float

    def moment(self, px: int, py: int) -> float:
        """int x^px y^py dA over the rectangle."""
        return ((self.x2 ** (px + 1) - self.x1 ** (px + 1)) / (px + 1)
                * (self.y2 ** (py + 1) - self.y1 ** (py + 1)) / (py + 1))


@dataclass(frozen=True)
class ElectrodeSprings:
    """Per volt^2 stiffness of an electrode set at gap `gap` (m).

    k_phi, k_theta: linear softening, N m/rad/V^2; k3_phi, k3_theta: cubic softening,
    N m/rad^3/V^2; k_cross: coefficient of -phi^2 theta^2 / 4 in V_e (omitted term), N m/V^2.
    """

    k_phi: float
    k_theta: float
    k3_phi: float
    k3_theta: float
    k_cross: float


def springs(rects: list[Rect], gap: float) -> ElectrodeSprings:
    """Electrostatic springs of a mirror-symmetric electrode set held at 1 V."""
    m = lambda px, py: sum(r.moment(px, py) for r in rects)  # noqa: E731
    e, g = EPSILON_0, gap
    return ElectrodeSprings(
        k_phi=e * m(0, 2) / g**3, k_theta=e * m(2, 0) / g**3,
        k3_phi=2 * e * m(0, 4) / g**5, k3_theta=2 * e * m(4, 0) / g**5,
        k_cross=12 * e * m(2, 2) / g**5,
    )


def drive_torque(rect: Rect, gap: float, bias: float, ac: float) -> float:
    """Torque amplitude M0 (N m) of a differential pair: `rect` (y > 0) at bias - ac sin Pt,
    its mirror image at bias + ac sin Pt. M = (1/2) sum V^2 dC/dphi = 2 eps0 bias ac S_y / g^2
    with S_y = int y dA; the ac^2 terms (a 2P stiffness ripple of relative size ac^2 / 2 bias^2)
    are left out."""
    return 2.0 * EPSILON_0 * bias * ac * rect.moment(0, 1) / gap**2
