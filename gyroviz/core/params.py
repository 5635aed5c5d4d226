"""Parameters: the nondimensional `Params` of eq. (8) and the dimensional `Device`.

Symbols follow the paper: tau = omega1 t, p = P/omega1 = 1 + sigma, I0 = Ix + Jx.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from gyroviz.errors import ParameterError

# A nominal drive resonance for the paper's cases, which give none: 3 kHz is typical of
# torsional MEMS gyroscopes and only sets the physical time axis (t = tau / omega1).
NOMINAL_OMEGA1 = 2.0 * math.pi * 3000.0
# omega1 only maps tau to seconds, but recordings stamp every sample with t in integer
# nanoseconds: far outside MEMS frequencies t overflows them (tiny omega1) or loses its
# resolution (huge omega1, a sample every few ns).
OMEGA1_MIN, OMEGA1_MAX = 1.0, 1e12


@dataclass(frozen=True)
class Params:
    """Nondimensional parameters of eqs. (8)-(12) and initial conditions of eq. (11).

    Parameters
    ----------
    omega_z : float
        Substrate angular rate Omega_z / omega1.
    f0 : float
        Drive torque amplitude M0 / (I0 omega1^2).
    c1, c2 : float
        Damping of the drive (gimbal, phi) and sense (plate, theta) modes, >= 0.
    alpha1, alpha2 : float
        Cubic stiffness k12/(I0 omega1^2) and k22/(Jy omega1^2); > 0 is softening.
    j1, j2, j3, j4 : float
        Inertia ratios of eq. (8).
    w : float
        Sense-to-drive frequency ratio omega2/omega1, > 0.
    sigma : float
        Detuning: the drive frequency is p = 1 + sigma, > -1.
    phi0, dphi0, theta0, dtheta0 : float
        Initial angles and rates, eq. (11). Default: at rest.
    omega1 : float
        Drive natural frequency in rad/s, 1 to 1e12; it only maps tau to seconds.
    """

    omega_z: float = 6.64e-5
    f0: float = 4.37e-7
    c1: float = 3.98e-5
    c2: float = 3.98e-5
    alpha1: float = 1.0
    alpha2: float = 1.0
    j1: float = -1.6e-16
    j2: float = -1.0
    j3: float = 1.0
    j4: float = 0.0
    w: float = 1.0
    sigma: float = 0.0
    phi0: float = 0.0
    dphi0: float = 0.0
    theta0: float = 0.0
    dtheta0: float = 0.0
    omega1: float = field(default=NOMINAL_OMEGA1)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ParameterError(f"{f.name}={value!r} is not a number; a finite real number is allowed")
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(f"{f.name}={value!r} is not finite; a finite real number is allowed")
            object.__setattr__(self, f.name, value)
        _require(self.c1 >= 0, "c1", self.c1, "damping must be >= 0")
        _require(self.c2 >= 0, "c2", self.c2, "damping must be >= 0")
        _require(self.w > 0, "w", self.w, "the frequency ratio must be > 0")
        _require(self.sigma > -1, "sigma", self.sigma, "the drive frequency p = 1 + sigma must be > 0, so sigma > -1")
        _require(OMEGA1_MIN <= self.omega1 <= OMEGA1_MAX, "omega1", self.omega1,
                 f"the drive natural frequency must be {OMEGA1_MIN:g} to {OMEGA1_MAX:g} rad/s (it maps tau to "
                 "seconds; MEMS devices have 1e3-1e6)")
        _require(self.j4 > -2, "j4", self.j4, "Ix + Jx cos^2(theta) + Jz sin^2(theta) > 0 needs j4 > -2")
        _require(self.mu > 0, "j2", self.j2, f"Jy/I0 = j4/2 - j2 must be > 0 (here {self.mu:g}), so j2 < j4/2")
        # j1..j4 come from six inertias, and (Jz - Jx)/Jy is both 1 - j3 and (j4/2)/(Jy/I0):
        # without this identity no rigid body has these ratios and the motion has no energy.
        j3 = self.rigid_j3
        if abs(self.j3 - j3) > 1e-9 * max(1.0, abs(j3)):
            raise ParameterError(
                f"j3={self.j3!r} is not allowed with j2={self.j2!r}, j4={self.j4!r}: a rigid plate has "
                f"(Jz-Jx)/Jy = 1 - j3 = j4/(j4 - 2 j2), so j3 = {j3!r}")

    # Derived quantities -----------------------------------------------------------------
    @property
    def p(self) -> float:
        """Nondimensional drive frequency p = 1 + sigma."""
        return 1.0 + self.sigma

    @property
    def mu(self) -> float:
        """Jy / I0 = j4/2 - j2: weighs the sense mode's energy against the drive's."""
        return 0.5 * self.j4 - self.j2

    @property
    def rigid_j3(self) -> float:
        """The j3 that j2 and j4 imply for a rigid plate: 1 - j4 / (j4 - 2 j2)."""
        return 1.0 - self.j4 / (self.j4 - 2.0 * self.j2)

    @property
    def drive_period(self) -> float:
        """One drive period in tau, 2 pi / p."""
        return 2.0 * math.pi / self.p

    def replace(self, **changes: float) -> "Params":
        """A copy with some fields changed (validated like the original)."""
        unknown = sorted(set(changes) - set(PARAM_NAMES))
        if unknown:
            raise ParameterError(f"unknown parameter {unknown[0]!r}; allowed: {', '.join(PARAM_NAMES)}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in PARAM_NAMES}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], *, source: str = "") -> "Params":
        unknown = sorted(set(values) - set(PARAM_NAMES))
        if unknown:
            where = f" in {source}" if source else ""
            raise ParameterError(f"unknown parameter {unknown[0]!r}{where}; allowed: {', '.join(PARAM_NAMES)}")
        return cls(**values)

    def as_array(self) -> np.ndarray:
        """The packed vector the compiled right-hand sides read (order of `RHS_FIELDS`)."""
        return np.array([getattr(self, n) for n in RHS_FIELDS[:-1]] + [self.p], dtype=np.float64)

    @property
    def y0(self) -> np.ndarray:
        """Initial state [phi, phi', theta, theta'] of eq. (11)."""
        return np.array([self.phi0, self.dphi0, self.theta0, self.dtheta0], dtype=np.float64)


PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Params))
# Index layout shared with gyroviz.core.equations.
RHS_FIELDS: tuple[str, ...] = ("omega_z", "f0", "c1", "c2", "alpha1", "alpha2",
                               "j1", "j2", "j3", "j4", "w", "p")


def _require(ok: bool, name: str, value: float, allowed: str) -> None:
    if not ok:
        raise ParameterError(f"{name}={value!r} is not allowed: {allowed}")


@dataclass(frozen=True)
class Device:
    """Dimensional parameters of the device (SI units), eqs. (3)-(8).

    Parameters
    ----------
    Ix, Iy, Iz : float
        Principal moments of inertia of the gimbal about O, kg m^2.
    Jx, Jy, Jz : float
        Principal moments of inertia of the sensing plate about O, kg m^2.
    k11, k21 : float
        Linear torsional stiffness of the outer (drive) and inner (sense) bars, N m/rad.
    k12, k22 : float
        Cubic softening coefficients of the bars, N m/rad^3 (V = k/2 x^2 - k'/4 x^4).
    C1, C2 : float
        Viscous damping of drive and sense, N m s/rad.
    M0 : float
        Drive torque amplitude, N m.
    P : float
        Drive angular frequency, rad/s.
    Omega_z : float
        Substrate angular rate, rad/s.
    """

    Ix: float
    Iy: float
    Iz: float
    Jx: float
    Jy: float
    Jz: float
    k11: float
    k12: float
    k21: float
    k22: float
    C1: float
    C2: float
    M0: float
    P: float
    Omega_z: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(value):
                raise ParameterError(f"{f.name}={value!r} is not allowed: a finite real number is required")
        for name in ("Ix", "Iy", "Iz", "Jx", "Jy", "Jz", "k11", "k21", "P"):
            _require(getattr(self, name) > 0, name, getattr(self, name), "must be > 0")

    @property
    def I0(self) -> float:
        return self.Ix + self.Jx

    @property
    def omega1(self) -> float:
        """Drive natural frequency sqrt(k11 / (Ix + Jx)), rad/s."""
        return math.sqrt(self.k11 / self.I0)

    @property
    def omega2(self) -> float:
        """Sense natural frequency sqrt(k21 / Jy), rad/s."""
        return math.sqrt(self.k21 / self.Jy)

    def to_params(self, **initial: float) -> Params:
        """The nondimensional parameters of eq. (8); `initial` sets phi0, dphi0, theta0, dtheta0."""
        I0, w1 = self.I0, self.omega1
        return Params(
            omega_z=self.Omega_z / w1,
            f0=self.M0 / (I0 * w1**2),
            c1=self.C1 / (I0 * w1),
            c2=self.C2 / (self.Jy * w1),
            alpha1=self.k12 / (I0 * w1**2),
            alpha2=self.k22 / (self.Jy * w1**2),
            j1=(self.Iz + self.Jz - self.Iy - self.Jy) / I0,
            j2=(self.Jz - self.Jx - self.Jy) / I0,
            j3=(self.Jy + self.Jx - self.Jz) / self.Jy,
            j4=(2 * self.Jz - 2 * self.Jx) / I0,
            w=self.omega2 / w1,
            sigma=self.P / w1 - 1.0,
            omega1=w1,
            **initial,
        )


def parse_value(key: str, text: str) -> float:
    """A float from CLI or file text, or a ParameterError naming key and value."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ParameterError(f"{key}={text!r} is not a number; a finite real number is allowed") from None
    if not math.isfinite(value):
        raise ParameterError(f"{key}={text!r} is not finite; a finite real number is allowed")
    return value
