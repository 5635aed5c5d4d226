"""Torsional stiffness of rectangular bars (Saint-Venant torsion).

Isotropic: J = (1/3) a b^3 [1 - (192/pi^5)(b/a) sum_{n odd} tanh(n pi a / 2b) / n^5], a >= b
(Timoshenko & Goodier, Theory of Elasticity, 3rd ed., sec. 109; Roark's Formulas, table 10.7).

Orthotropic (silicon bar with different shear moduli G_w in the axis-width plane and G_t in
the axis-thickness plane): scaling the width coordinate by sqrt(G_t/G_w) turns the stress
function equation into the isotropic one (Lekhnitskii, Theory of Elasticity of an Anisotropic
Body, sec. 28), so T/twist = G_w sqrt(G_w/G_t) J_iso(w sqrt(G_t/G_w), t).
"""

from __future__ import annotations

import math


def torsion_constant(a: float, b: float, terms: int = 50) -> float:
    """Torsion constant J (m^4) of an isotropic a x b rectangle (any order of a, b)."""
    a, b = max(a, b), min(a, b)
    s = sum(math.tanh(n * math.pi * a / (2 * b)) / n**5 for n in range(1, 2 * terms, 2))
    return a * b**3 / 3.0 * (1.0 - 192.0 / math.pi**5 * (b / a) * s)


def torsional_rigidity(width: float, thickness: float, G_width: float, G_thickness: float) -> float:
    """Torsional rigidity GJ (N m^2) of an orthotropic rectangular bar.

    Parameters
    ----------
    width, thickness : float
        Section sides in m; `width` lies in the wafer plane.
    G_width, G_thickness : float
        Shear moduli (Pa) of the shears in the (axis, width) and (axis, thickness) planes.
    """
    r = math.sqrt(G_thickness / G_width)
    return G_width / r * torsion_constant(width * r, thickness)


def bar_stiffness(length: float, width: float, thickness: float, G_width: float, G_thickness: float,
                  count: int = 2) -> float:
    """Torsional stiffness k = count GJ / L (N m/rad) of `count` equal bars twisted together."""
    return count * torsional_rigidity(width, thickness, G_width, G_thickness) / length
