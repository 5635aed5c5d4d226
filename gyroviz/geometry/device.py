"""From the geometry and operating point to a `Device` and its nondimensional `Params`.

Stiffness: the torsion bars (Saint-Venant, silicon <110> moduli) minus the electrostatic
springs of the bias voltages; the cubic softening k12, k22 is the electrostatic one (see
gyroviz.geometry.electrostatics). Inertia: from the meshes (gyroviz.geometry.mass).
Damping: C = I omega / Q for each mode. Drive: the differential electrode pair's torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from gyroviz.core.params import Device, Params
from gyroviz.errors import ParameterError
from gyroviz.geometry.electrostatics import ElectrodeSprings, Rect, drive_torque, springs
from gyroviz.geometry.geometry import Geometry, Operation
from gyroviz.geometry.mass import MassProperties, body_mass, part_mass
from gyroviz.geometry.materials import G_THICKNESS, G_WIDTH
from gyroviz.geometry.meshes import UM, build_parts
from gyroviz.geometry.stiffness import bar_stiffness


def drive_electrodes(g: Geometry) -> tuple[Rect, Rect]:
    """Under the frame's two sides along x (+y side first), in m."""
    x, y0, y1 = g.frame_outer_x / 2 * UM, g.frame_inner_y / 2 * UM, g.frame_outer_y / 2 * UM
    return Rect(-x, x, y0, y1), Rect(-x, x, -y1, -y0)


def sense_electrodes(g: Geometry) -> tuple[Rect, Rect]:
    """Under the plate's two halves at +-x, outside the proof mass pit, in m."""
    x0 = (g.pit_x / 2 if g.has_proof_mass else 0.0) * UM
    x1, y = g.plate_x / 2 * UM, g.sense_electrode_y / 2 * UM
    return Rect(x0, x1, -y, y), Rect(-x1, -x0, -y, y)


@dataclass(frozen=True)
class DeviceDesign:
    """Everything the geometry and operating point imply, in SI units.

    Attributes
    ----------
    gimbal, plate, proof_mass : MassProperties
        About O; `plate` includes the proof mass (`proof_mass` is None without one).
    k11_bars, k21_bars : float
        Torsional stiffness of the outer (drive) and inner (sense) bar pairs, N m/rad.
    drive_springs, sense_springs : ElectrodeSprings
        Electrostatic springs per volt^2 of the drive and sense electrode sets.
    sense_bias : float
        Sense bias in volts (solved for w = 1 if the operation left it out).
    device : Device
        Ix..Jz, k11 (net), k12, k21 (net), k22, C1, C2, M0, P, Omega_z.
    params : Params
        `device.to_params()`, the nondimensional parameters of eq. (8).
    """

    geometry: Geometry
    operation: Operation
    gimbal: MassProperties
    plate: MassProperties
    proof_mass: MassProperties | None
    k11_bars: float
    k21_bars: float
    drive_springs: ElectrodeSprings
    sense_springs: ElectrodeSprings
    sense_bias: float
    device: Device
    params: Params

    @property
    def f1(self) -> float:
        """Drive natural frequency, Hz."""
        return self.device.omega1 / (2 * math.pi)

    @property
    def f2(self) -> float:
        """Sense natural frequency, Hz."""
        return self.device.omega2 / (2 * math.pi)

    @property
    def f1_bars(self) -> float:
        """Drive frequency of the bars alone (no bias), Hz."""
        return math.sqrt(self.k11_bars / self.device.I0) / (2 * math.pi)

    @property
    def f2_bars(self) -> float:
        """Sense frequency of the bars alone (no bias), Hz."""
        return math.sqrt(self.k21_bars / self.device.Jy) / (2 * math.pi)

    @property
    def k_cross(self) -> float:
        """Coefficient of the omitted electrostatic -phi^2 theta^2 / 4 potential term, N m."""
        return self.sense_bias**2 * self.sense_springs.k_cross

    @property
    def touchdown_angles(self) -> tuple[float, float]:
        """Tilt (rad) at which the frame's edge, and the plate's, would touch the electrodes."""
        g = self.geometry
        return g.gap / (g.frame_outer_y / 2), g.gap / (g.plate_x / 2)

    def to_dict(self) -> dict:
        d, p, g = self.device, self.params, self.geometry
        Ix, Iy, Iz = self.gimbal.principal
        Jx, Jy, Jz = self.plate.principal
        return {
            "geometry_um": g.to_dict(),
            "operation": {**self.operation.to_dict(), "sense_bias": self.sense_bias},
            "masses_kg": {"gimbal": self.gimbal.mass, "plate": self.plate.mass,
                          "proof_mass": self.proof_mass.mass if self.proof_mass else 0.0},
            "plate_center_m": [float(c) for c in self.plate.center],
            "inertia_kg_m2": {"Ix": Ix, "Iy": Iy, "Iz": Iz, "Jx": Jx, "Jy": Jy, "Jz": Jz,
                              "max_product_of_inertia": max(self.gimbal.off_diagonal, self.plate.off_diagonal)},
            "stiffness": {"k11": d.k11, "k12": d.k12, "k21": d.k21, "k22": d.k22,
                          "k11_bars": self.k11_bars, "k21_bars": self.k21_bars,
                          "k_cross_omitted": self.k_cross,
                          "G_width_Pa": G_WIDTH, "G_thickness_Pa": G_THICKNESS},
            "damping": {"C1": d.C1, "C2": d.C2, "Q1": self.operation.Q1, "Q2": self.operation.Q2},
            "drive": {"M0": d.M0, "P": d.P, "Omega_z": d.Omega_z},
            "frequencies_hz": {"f1": self.f1, "f2": self.f2, "f1_bars": self.f1_bars, "f2_bars": self.f2_bars},
            "touchdown_rad": {"phi": self.touchdown_angles[0], "theta": self.touchdown_angles[1]},
            "nondimensional": {k: getattr(p, k) for k in ("j1", "j2", "j3", "j4", "w", "alpha1", "alpha2",
                                                          "c1", "c2", "f0", "omega_z", "sigma")},
            "omega1": d.omega1, "omega2": d.omega2,
            "params": p.to_dict(),
        }


def design(geometry: Geometry | None = None, operation: Operation | None = None) -> DeviceDesign:
    """The `DeviceDesign` (inertias, stiffnesses, `Device`, `Params`) of a geometry."""
    g = geometry if geometry is not None else Geometry()
    op = operation if operation is not None else Operation()
    parts = build_parts(g)
    gimbal, plate = body_mass(parts, "gimbal"), body_mass(parts, "plate")
    proof = part_mass(parts["proof_mass"]) if "proof_mass" in parts else None
    Ix, Iy, Iz = gimbal.principal
    Jx, Jy, Jz = plate.principal
    I0 = Ix + Jx
    t = g.thickness * UM
    k11_bars = bar_stiffness(g.outer_bar_length * UM, g.outer_bar_width * UM, t, G_WIDTH, G_THICKNESS)
    k21_bars = bar_stiffness(g.inner_bar_length * UM, g.inner_bar_width * UM, t, G_WIDTH, G_THICKNESS)
    gap = g.gap * UM
    ds, ss = springs(list(drive_electrodes(g)), gap), springs(list(sense_electrodes(g)), gap)
    V1 = op.drive_bias
    k11_drive = k11_bars - V1**2 * ds.k_phi
    if op.sense_bias is None:
        # w = 1: (k11_drive - V2^2 s_phi)/I0 = (k21_bars - V2^2 s_theta)/Jy, linear in V2^2
        slope = ss.k_theta / Jy - ss.k_phi / I0
        excess = k21_bars / Jy - k11_drive / I0
        if slope <= 0 or excess < 0:
            raise ParameterError(
                f"operation.sense_bias cannot tune the sense mode ({math.sqrt(k21_bars / Jy) / 2 / math.pi:.6g} Hz "
                f"from the bars) onto the drive ({math.sqrt(max(k11_drive, 0) / I0) / 2 / math.pi:.6g} Hz): the bias only "
                f"lowers it; allowed: a sense mode above the drive (shorter or wider inner bars), or an explicit sense_bias")
        V2 = math.sqrt(excess / slope)
    else:
        V2 = op.sense_bias
    k11 = k11_drive - V2**2 * ss.k_phi
    k21 = k21_bars - V2**2 * ss.k_theta
    if k11 <= 0:
        raise ParameterError(f"operation.drive_bias={V1:g} V pulls the drive mode in (net k11 = {k11:.3g} N m/rad <= 0); "
                             f"allowed: drive_bias < {math.sqrt((k11_bars - V2**2 * ss.k_phi) / ds.k_phi):.4g} V")
    if k21 <= 0:
        raise ParameterError(f"operation.sense_bias={V2:g} V pulls the sense mode in (net k21 = {k21:.3g} N m/rad <= 0); "
                             f"allowed: sense_bias < {math.sqrt(k21_bars / ss.k_theta):.4g} V")
    omega1, omega2 = math.sqrt(k11 / I0), math.sqrt(k21 / Jy)
    device = Device(
        Ix=Ix, Iy=Iy, Iz=Iz, Jx=Jx, Jy=Jy, Jz=Jz,
        k11=k11, k12=V1**2 * ds.k3_phi + V2**2 * ss.k3_phi,
        k21=k21, k22=V2**2 * ss.k3_theta,
        C1=I0 * omega1 / op.Q1, C2=Jy * omega2 / op.Q2,
        M0=drive_torque(drive_electrodes(g)[0], gap, V1, op.drive_ac),
        P=(1.0 + op.sigma) * omega1, Omega_z=op.Omega_z,
    )
    return DeviceDesign(g, op, gimbal, plate, proof, k11_bars, k21_bars, ds, ss, V2, device, device.to_params())


@lru_cache(maxsize=1)
def _default_design() -> DeviceDesign:
    return design()


def device_params(geometry: Geometry | None = None, operation: Operation | None = None) -> Params:
    """`Params` of the modelled device (the `device` preset when called without arguments)."""
    if geometry is None and operation is None:
        return _default_design().params
    return design(geometry, operation).params
