"""Mass properties of the bodies about the common centre O, from their meshes.

The gimbal counts its frame and the inner torsion bars: both turn with it by phi about x,
and a Rayleigh lumping of the bars' own twist about y would add a third of their moment
about their own axis (6e-7 of Jy) to the plate, which is left out. The outer bars are not
counted: their root is fixed, they only twist about their own axis x, and the same lumping
would add 1.4e-6 of Ix to the gimbal. The plate counts the silicon plate and the gold proof mass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from gyroviz.geometry.materials import DENSITY
from gyroviz.geometry.meshes import Part


@dataclass(frozen=True)
class MassProperties:
    """Mass (kg), mass centre (m) and inertia tensor about O (kg m^2, 3x3) of a rigid body."""

    mass: float
    center: np.ndarray
    inertia: np.ndarray

    @property
    def principal(self) -> tuple[float, float, float]:
        """Diagonal (Ixx, Iyy, Izz): the body axes are principal axes by symmetry."""
        x, y, z = (float(v) for v in np.diag(self.inertia))
        return x, y, z

    @property
    def off_diagonal(self) -> float:
        """Largest product of inertia relative to the largest moment (0 for a symmetric body)."""
        I = self.inertia
        return float(np.max(np.abs(I - np.diag(np.diag(I)))) / np.max(np.abs(np.diag(I))))

    def __add__(self, other: MassProperties) -> MassProperties:
        m = self.mass + other.mass
        return MassProperties(m, (self.mass * self.center + other.mass * other.center) / m,
                              self.inertia + other.inertia)


def mass_properties(mesh: trimesh.Trimesh, density: float) -> MassProperties:
    """Mass properties of a closed mesh of uniform `density`, the inertia about the origin O."""
    props = trimesh.triangles.mass_properties(mesh.triangles, density=density)
    m, c = float(props["mass"]), np.asarray(props["center_mass"], float)
    # parallel-axis theorem from the mass centre to O
    inertia = np.asarray(props["inertia"], float) + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    return MassProperties(m, c, inertia)


def part_mass(part: Part) -> MassProperties:
    return mass_properties(part.mesh, DENSITY[part.material])


def body_mass(parts: dict[str, Part], body: str) -> MassProperties:
    """Sum over the parts of `body` (gimbal: frame + inner bars; plate: plate + proof mass)."""
    members = [part_mass(p) for p in parts.values() if p.body == body]
    total = members[0]
    for m in members[1:]:
        total = total + m
    return total
