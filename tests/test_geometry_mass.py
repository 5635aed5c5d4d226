"""Mass properties, torsion and electrostatic springs against closed forms and hand computations."""

import math

import numpy as np
import pytest
import trimesh

import gyroviz.geometry as G
from gyroviz.geometry.electrostatics import Rect, drive_torque, springs
from gyroviz.geometry.materials import (EPSILON_0, GOLD_DENSITY, SILICON_C11, SILICON_C12, SILICON_C44,
                                        SILICON_DENSITY, shear_moduli)
from gyroviz.geometry.meshes import rectangular_frame
from gyroviz.geometry.stiffness import torsion_constant, torsional_rigidity

UM = 1e-6


def box_I(m, a, b, c, offset=(0.0, 0.0, 0.0)):
    """Closed-form inertia about the origin of an a x b x c box centred at `offset`."""
    d = np.asarray(offset)
    I = np.diag([m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12])
    return I + m * (d @ d * np.eye(3) - np.outer(d, d))


def test_box_inertia_about_origin_matches_closed_form():
    a, b, c, off = 3e-4, 2e-4, 5e-5, (1e-4, -2e-4, 3e-5)
    mesh = trimesh.creation.box(extents=(a, b, c), transform=trimesh.transformations.translation_matrix(off))
    mp = G.mass_properties(mesh, SILICON_DENSITY)
    m = SILICON_DENSITY * a * b * c
    assert mp.mass == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(mp.center, off, atol=1e-18)
    np.testing.assert_allclose(mp.inertia, box_I(m, a, b, c, off), rtol=1e-10, atol=1e-12 * m * a * a)


def test_rectangular_frame_inertia_matches_closed_form():
    ox, oy, ix, iy, t = 680.0, 740.0, 520.0, 580.0, 20.0
    mesh = rectangular_frame(ox, oy, ix, iy, t)
    assert mesh.is_watertight and mesh.body_count == 1
    mp = G.mass_properties(mesh, 1.0)
    # frame = outer box - inner box (same thickness, same centre)
    I = box_I(ox * oy * t, ox, oy, t) - box_I(ix * iy * t, ix, iy, t)
    assert mp.mass == pytest.approx((ox * oy - ix * iy) * t, rel=1e-12)
    np.testing.assert_allclose(np.diag(mp.inertia), np.diag(I), rtol=1e-10)
    # thin-walled check of the formula itself: Ix of four sides by hand
    w = (ox - ix) / 2
    sides_y = 2 * box_I(ox * w * t, ox, w, t, (0, (iy + w) / 2, 0))   # the two sides along x
    sides_x = 2 * box_I(w * iy * t, w, iy, t, ((ix + w) / 2, 0, 0))   # the two sides along y
    np.testing.assert_allclose(np.diag(mp.inertia), np.diag(sides_y + sides_x), rtol=1e-10)


def hand_inertias(g: G.Geometry):
    """Gimbal (frame + inner bars) and plate (plate with hole + gold block) about O, by hand."""
    t = g.thickness * UM
    ox, oy, ix, iy = (v * UM for v in (g.frame_outer_x, g.frame_outer_y, g.frame_inner_x, g.frame_inner_y))
    rho = SILICON_DENSITY
    Ig = box_I(rho * ox * oy * t, ox, oy, t) - box_I(rho * ix * iy * t, ix, iy, t)
    L, bw, py = g.inner_bar_length * UM, g.inner_bar_width * UM, g.plate_y * UM
    for s in (-1, 1):  # free length of the inner bars, between plate and frame
        Ig = Ig + box_I(rho * bw * L * t, bw, L, t, (0, s * (py / 2 + L / 2), 0))
    px, ax, ay, H = g.plate_x * UM, g.proof_mass_x * UM, g.proof_mass_y * UM, g.proof_mass_height * UM
    Jp = box_I(rho * px * py * t, px, py, t)
    if g.has_proof_mass:
        Jp = Jp - box_I(rho * ax * ay * t, ax, ay, t) + box_I(GOLD_DENSITY * ax * ay * H, ax, ay, H)
    return np.diag(Ig), np.diag(Jp)


def j_values(I, J):
    (Ix, Iy, Iz), (Jx, Jy, Jz) = I, J
    I0 = Ix + Jx
    return {"j1": (Iz + Jz - Iy - Jy) / I0, "j2": (Jz - Jx - Jy) / I0,
            "j3": (Jy + Jx - Jz) / Jy, "j4": 2 * (Jz - Jx) / I0}


@pytest.fixture(scope="module")
def default_design():
    return G.design()


def test_plate_with_post_inertias_and_j_values_match_hand_computation(default_design):
    g = default_design.geometry
    I, J = hand_inertias(g)
    np.testing.assert_allclose(default_design.gimbal.principal, I, rtol=1e-9)
    np.testing.assert_allclose(default_design.plate.principal, J, rtol=1e-9)
    p = default_design.params
    for k, v in j_values(I, J).items():
        assert getattr(p, k) == pytest.approx(v, rel=1e-8), k
    # the tall post gives a real Coriolis coupling
    assert p.j3 > 0.5 and p.j2 < -0.1
    # mass centre of the plate at O, principal axes along x, y, z
    np.testing.assert_allclose(default_design.plate.center, 0.0, atol=1e-12)
    assert default_design.plate.off_diagonal < 1e-12 and default_design.gimbal.off_diagonal < 1e-12


def test_flat_plate_without_post_has_no_coriolis_coupling():
    g = G.Geometry(proof_mass_height=0.0)
    d = G.design(g, G.Operation(sense_bias=0.0))
    Jx, Jy, Jz = d.plate.principal
    assert Jz == pytest.approx(Jx + Jy, rel=1e-3)            # thin plate: Jz = Jx + Jy
    # j3 = (Jx + Jy - Jz)/Jy = 2 t^2 / (Lx^2 + t^2) exactly for a box, -> 0 as t/L -> 0
    t, Lx = g.thickness, g.plate_x
    assert d.params.j3 == pytest.approx(2 * t * t / (Lx * Lx + t * t), rel=1e-9)
    assert abs(d.params.j3) < 0.01 and abs(d.params.j2) < 0.01


def test_silicon_shear_moduli_along_110_and_100():
    Gw, Gt = shear_moduli((1, 1, 0), (1, -1, 0))
    assert Gw == pytest.approx((SILICON_C11 - SILICON_C12) / 2, rel=1e-12)  # 50.9 GPa, in plane
    assert Gt == pytest.approx(SILICON_C44, rel=1e-12)                       # 79.6 GPa
    assert shear_moduli((1, 0, 0), (0, 1, 0)) == pytest.approx((SILICON_C44, SILICON_C44), rel=1e-12)
    assert shear_moduli((1, -1, 0), (1, 1, 0)) == pytest.approx((Gw, Gt), rel=1e-12)  # symmetry


@pytest.mark.parametrize("ratio, k", [(1.0, 0.1406), (1.5, 0.1958), (2.0, 0.2287), (3.0, 0.2633),
                                      (5.0, 0.2913), (10.0, 0.3123)])
def test_torsion_constant_matches_tabulated_coefficients(ratio, k):
    # J = k a b^3 (Timoshenko & Goodier, table in sec. 109)
    assert torsion_constant(ratio, 1.0) / ratio == pytest.approx(k, abs=6e-5)
    assert torsion_constant(1.0, ratio) == torsion_constant(ratio, 1.0)


def test_orthotropic_rigidity_limits():
    Gw, Gt = 50.9e9, 79.6e9
    assert torsional_rigidity(8e-6, 20e-6, Gw, Gw) == pytest.approx(Gw * torsion_constant(8e-6, 20e-6), rel=1e-12)
    # thin strips: the shear across the thin direction carries the torque
    assert torsional_rigidity(1e-3, 1e-6, Gw, Gt) == pytest.approx(Gw * 1e-3 * 1e-18 / 3, rel=2e-3)
    assert torsional_rigidity(1e-6, 1e-3, Gw, Gt) == pytest.approx(Gt * 1e-3 * 1e-18 / 3, rel=2e-3)


def _capacitance(rects, gap, phi, theta, n=400):
    """eps0 int dA / (g + y phi - x theta) by the exact x-integral (log) and Gauss-Legendre in y."""
    total = 0.0
    yq, wq = np.polynomial.legendre.leggauss(n)
    for r in rects:
        y = 0.5 * (r.y2 - r.y1) * yq + 0.5 * (r.y2 + r.y1)
        w = 0.5 * (r.y2 - r.y1) * wq
        base = gap + y * phi
        if theta == 0.0:
            inner = (r.x2 - r.x1) / base
        else:
            inner = (np.log(base - r.x1 * theta) - np.log(base - r.x2 * theta)) / theta
        total += np.sum(w * inner)
    return EPSILON_0 * total


@pytest.mark.slow
def test_electrostatic_springs_match_the_exact_capacitance():
    g = G.Geometry()
    from gyroviz.geometry.device import drive_electrodes, sense_electrodes
    gap = g.gap * UM
    for rects, axis in ((list(drive_electrodes(g)), "phi"), (list(sense_electrodes(g)), "theta")):
        s = springs(rects, gap)
        h = 2e-3 * gap / max(abs(v) for r in rects for v in (r.x1, r.x2, r.y1, r.y2))
        angles = h * np.arange(-6, 7)
        # V_e = -C/2 at 1 V; fit an even polynomial: V_e = c0 + c2 a^2 + c4 a^4 + c6 a^6
        Ve = np.array([-0.5 * _capacitance(rects, gap, a if axis == "phi" else 0.0,
                                           a if axis == "theta" else 0.0) for a in angles])
        c = np.polynomial.polynomial.polyfit(angles / h, Ve, [0, 2, 4, 6])
        k_lin, k_cub = (s.k_phi, s.k3_phi) if axis == "phi" else (s.k_theta, s.k3_theta)
        assert 2 * c[2] / h**2 == pytest.approx(-k_lin, rel=1e-6)    # V = k phi^2/2 - k' phi^4/4
        assert -4 * c[4] / h**4 == pytest.approx(k_cub, rel=1e-3)


@pytest.mark.slow
def test_drive_torque_matches_energy_derivative():
    g = G.Geometry()
    from gyroviz.geometry.device import drive_electrodes
    plus, minus = drive_electrodes(g)
    gap, bias, ac = g.gap * UM, 10.0, 0.1
    # torque at phi = 0 with the ac voltage at its peak: M = d/dphi sum V^2 C / 2
    h = 1e-7
    dC = lambda r: (_capacitance([r], gap, h, 0.0) - _capacitance([r], gap, -h, 0.0)) / (2 * h)  # noqa: E731
    M = 0.5 * ((bias - ac) ** 2 * dC(plus) + (bias + ac) ** 2 * dC(minus))
    assert drive_torque(plus, gap, bias, ac) == pytest.approx(M, rel=1e-6)
