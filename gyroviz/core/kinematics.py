"""Orientations and body angular velocities of the gimbal and the plate (docs/equations.md §1).

Gimbal R1 = Rz(Omega_z t) Rx(phi); plate R = Rz(Omega_z t) Rx(phi) Ry(theta), active and
intrinsic. Quaternions are (x, y, z, w), Rerun's and Foxglove's order. All functions are
vectorised over samples; angles in rad, Omega_z t = omega_z tau.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def axis_quat(angle: np.ndarray, axis: int) -> np.ndarray:
    """(x, y, z, w) quaternions of rotations by `angle` about coordinate `axis`."""
    q = np.zeros((*np.shape(angle), 4))
    q[..., axis] = np.sin(0.5 * np.asarray(angle))
    q[..., 3] = np.cos(0.5 * np.asarray(angle))
    return q


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of (x, y, z, w) quaternions, broadcast over leading axes."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit (x, y, z, w) quaternions."""
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def rot_x(a): return quat_to_matrix(axis_quat(a, 0))
def rot_y(a): return quat_to_matrix(axis_quat(a, 1))
def rot_z(a): return quat_to_matrix(axis_quat(a, 2))


@dataclass(frozen=True)
class Orientations:
    """World orientations of the substrate, the gimbal and the plate, per sample.

    `*_quat` are (n, 4) (x, y, z, w); `*_matrix` are (n, 3, 3). The local quaternions
    `gimbal_local` (phi about x) and `plate_local` (theta about the gimbal's y) are what a
    parent-child scene graph needs.
    """

    substrate_quat: np.ndarray
    gimbal_local: np.ndarray
    plate_local: np.ndarray
    gimbal_quat: np.ndarray
    plate_quat: np.ndarray

    @property
    def gimbal_matrix(self) -> np.ndarray:
        return quat_to_matrix(self.gimbal_quat)

    @property
    def plate_matrix(self) -> np.ndarray:
        return quat_to_matrix(self.plate_quat)


def orientations(substrate_angle, phi, theta) -> Orientations:
    """Orientations for substrate angle Omega_z t, drive angle phi and sense angle theta."""
    qz = axis_quat(np.asarray(substrate_angle, float), 2)
    qx = axis_quat(np.asarray(phi, float), 0)
    qy = axis_quat(np.asarray(theta, float), 1)
    g = quat_mul(qz, qx)
    return Orientations(qz, qx, qy, g, quat_mul(g, qy))


def angular_velocities(omega_z: float, phi, dphi, theta, dtheta) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame angular velocities (eqs. 1-2) of the gimbal (in F1) and of the plate (in F).

    With nondimensional rates (d/dtau) and omega_z they come out per unit omega1.
    """
    phi, dphi, theta, dtheta = (np.asarray(a, float) for a in (phi, dphi, theta, dtheta))
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    gimbal = np.stack([dphi, omega_z * sp, omega_z * cp], axis=-1)
    plate = np.stack([dphi * ct - omega_z * cp * st, dtheta + omega_z * sp, dphi * st + omega_z * cp * ct], axis=-1)
    return gimbal, plate
