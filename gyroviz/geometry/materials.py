"""Material constants of the device, with their sources.

Silicon is cubic: its shear modulus depends on the directions of the shear. The torsion bars
run along <110> in a (100) wafer (parallel to the wafer flat, the usual layout), so the two
shears that carry the torque are computed here from the stiffness constants, not typed in.
"""

from __future__ import annotations

import numpy as np

# Densities, kg/m^3 (silicon: CRC Handbook; gold: CRC Handbook, 19.30 g/cm^3 at 20 C).
SILICON_DENSITY = 2329.0
GOLD_DENSITY = 19300.0
DENSITY = {"silicon": SILICON_DENSITY, "gold": GOLD_DENSITY}

# Stiffness constants of single-crystal silicon, Pa (Hopcroft, Nix & Kenny, "What is the
# Young's modulus of silicon?", J. Microelectromech. Syst. 19(2), 229-238, 2010, Table I).
SILICON_C11 = 165.7e9
SILICON_C12 = 63.9e9
SILICON_C44 = 79.6e9

EPSILON_0 = 8.8541878128e-12  # vacuum permittivity, F/m (CODATA 2018)


def _stiffness_tensor(c11: float, c12: float, c44: float) -> np.ndarray:
    C = np.zeros((3, 3, 3, 3))
    for i in range(3):
        for j in range(3):
            for k in range(3):
                for l in range(3):
                    C[i, j, k, l] = (c12 * (i == j) * (k == l)
                                     + c44 * ((i == k) * (j == l) + (i == l) * (j == k))
                                     + (c11 - c12 - 2 * c44) * (i == j == k == l))
    return C


def shear_moduli(axis, width, thickness=(0.0, 0.0, 1.0)) -> tuple[float, float]:
    """Shear moduli (G_width, G_thickness) of silicon for a bar along `axis`.

    G_width is the modulus of the shear in the (axis, width) plane, G_thickness in the
    (axis, thickness) plane; both are 1/S'_ijij of the compliance rotated into the bar's frame.
    The directions are crystal vectors, e.g. axis (1, 1, 0), width (1, -1, 0), thickness (0, 0, 1).

    For <110> bars in a (100) wafer this gives G_width = (C11 - C12)/2 = 50.9 GPa (in-plane) and
    G_thickness = C44 = 79.6 GPa; for <100> bars both are C44.
    """
    R = np.array([np.asarray(v, float) / np.linalg.norm(v) for v in (axis, width, thickness)])
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-12):
        raise ValueError("axis, width and thickness must be mutually orthogonal")
    C = _stiffness_tensor(SILICON_C11, SILICON_C12, SILICON_C44)
    Cr = np.einsum("ai,bj,ck,dl,ijkl->abcd", R, R, R, R, C)
    # Voigt 6x6 and its inverse: engineering shear modulus of plane (a, b) is 1 / S_voigt.
    pairs = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]
    M = np.array([[Cr[i, j, k, l] for (k, l) in pairs] for (i, j) in pairs])
    S = np.linalg.inv(M)
    return float(1.0 / S[5, 5]), float(1.0 / S[4, 4])


# Bars along [110] of a (100) wafer: width along [1-10] (in plane), thickness along [001].
G_WIDTH, G_THICKNESS = shear_moduli((1, 1, 0), (1, -1, 0))
