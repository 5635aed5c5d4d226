"""The device geometry (micrometres) and its operating point, loadable from TOML.

Layout (Fig. 1 of the paper; O at the origin, z up, the structural layer's mid-plane at z = 0):
the sensing plate (part 3) hangs on two inner torsion bars along y inside a rectangular gimbal
frame (part 2), which hangs on two outer torsion bars along x from two clamp pads, each
carried by two anchors (part 1) on the substrate. A gold proof mass fills a square hole in the
plate's centre, centred on the mid-plane so that O stays the plate's mass centre; its lower
half sinks into a pit etched in the substrate. Electrodes on the substrate, a gap below the
structure, drive the gimbal (under the frame's two sides along x) and sense/tune the plate
(under the plate's two halves at +-x).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping

from gyroviz.tomlfile import read_toml
from gyroviz.errors import ParameterError


def _check_numbers(obj: Any, what: str, optional: tuple[str, ...] = ()) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if value is None and f.name in optional:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f"{what}.{f.name}={value!r} is not allowed: a finite number is required")
        object.__setattr__(obj, f.name, float(value))


def _refuse(ok: bool, message: str) -> None:
    if not ok:
        raise ParameterError(message)


@dataclass(frozen=True)
class Geometry:
    """Dimensions of the gimbal gyroscope, in micrometres.

    The default is a mode-matchable device of the Draper type (double gimbal on torsion bars
    with a tall electroplated gold inertial element, Greiff et al., Transducers '91) drawn in a
    20 um silicon-on-insulator layer; docs/geometry.md gives the reasoning for each value.

    Parameters
    ----------
    thickness : float
        Structural silicon layer (frame, plate, bars, clamp pads).
    gap : float
        From the layer's underside to the substrate electrodes.
    plate_x, plate_y : float
        Sensing plate, along the drive axis x and the sense axis y.
    proof_mass_x, proof_mass_y, proof_mass_height : float
        Gold proof mass through the plate's centre, centred on the mid-plane. A height of 0
        means none (a flat plate: Jz = Jx + Jy, so j2 = j3 = 0 and no Coriolis coupling);
        otherwise the height must be at least `thickness`.
    frame_inner_x, frame_inner_y, frame_width : float
        Opening of the gimbal frame and the width of its sides. The inner bars span
        (frame_inner_y - plate_y) / 2, the plate's clearance along x is (frame_inner_x - plate_x) / 2.
    inner_bar_width : float
        Width (in plane) of the two inner (sense) torsion bars along y.
    outer_bar_length, outer_bar_width : float
        The two outer (drive) torsion bars along x, from the frame to the clamp pads.
    anchor_size, anchor_spacing : float
        Square anchors, two per clamp pad, their centres `anchor_spacing` apart along y.
    pit_clearance : float
        Clearance of the substrate pit around and below the proof mass.
    sense_electrode_y : float
        Width along y of the two sense electrodes, centred on the sense axis; they span x from
        the pit to the plate's edge. Narrow electrodes keep the drive motion from changing the
        sense gap (the omitted phi^2 theta^2 term grows as this width cubed).
    substrate_thickness, substrate_margin : float
        The substrate slab as drawn (a real one is ~500 um) and how far it extends beyond the
        clamp pads and the frame.
    """

    thickness: float = 20.0
    gap: float = 10.0
    plate_x: float = 400.0
    plate_y: float = 400.0
    proof_mass_x: float = 150.0
    proof_mass_y: float = 150.0
    proof_mass_height: float = 150.0
    frame_inner_x: float = 520.0
    frame_inner_y: float = 580.0
    frame_width: float = 80.0
    inner_bar_width: float = 4.0
    outer_bar_length: float = 200.0
    outer_bar_width: float = 8.0
    anchor_size: float = 60.0
    anchor_spacing: float = 200.0
    pit_clearance: float = 20.0
    sense_electrode_y: float = 100.0
    substrate_thickness: float = 150.0
    substrate_margin: float = 100.0

    def __post_init__(self) -> None:
        _check_numbers(self, "geometry")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "proof_mass_height":
                _refuse(v >= 0, f"geometry.{f.name}={v:g} is not allowed: a height must be >= 0 um (0 = no proof mass)")
            else:
                _refuse(v > 0, f"geometry.{f.name}={v:g} is not allowed: a size must be > 0 um")
        self._check_fit()

    def _check_fit(self) -> None:
        g = self
        fits = [
            (g.plate_x < g.frame_inner_x, "plate_x", g.plate_x, f"< frame_inner_x = {g.frame_inner_x:g} (the plate must clear the frame)"),
            (g.plate_y < g.frame_inner_y, "plate_y", g.plate_y, f"< frame_inner_y = {g.frame_inner_y:g} (room for the inner bars)"),
            (g.inner_bar_width < g.plate_x, "inner_bar_width", g.inner_bar_width, f"< plate_x = {g.plate_x:g}"),
            (g.outer_bar_width < g.frame_outer_y, "outer_bar_width", g.outer_bar_width, f"< the frame's outer width {g.frame_outer_y:g}"),
            (g.anchor_spacing > g.anchor_size, "anchor_spacing", g.anchor_spacing, f"> anchor_size = {g.anchor_size:g} (two anchors per pad)"),
            (g.outer_bar_width < g.pad_y, "outer_bar_width", g.outer_bar_width, f"< the clamp pad's length {g.pad_y:g}"),
            (g.sense_electrode_y <= g.plate_y, "sense_electrode_y", g.sense_electrode_y, f"<= plate_y = {g.plate_y:g}"),
        ]
        if g.has_proof_mass:
            fits += [
                (g.proof_mass_height >= g.thickness, "proof_mass_height", g.proof_mass_height, f">= thickness = {g.thickness:g}, or 0 (none)"),
                (g.pit_x < g.plate_x, "proof_mass_x", g.proof_mass_x,
                 f"< plate_x - 2 pit_clearance = {g.plate_x - 2 * g.pit_clearance:g} (room for the sense electrodes)"),
                (g.pit_y < g.plate_y, "proof_mass_y", g.proof_mass_y,
                 f"< plate_y - 2 pit_clearance = {g.plate_y - 2 * g.pit_clearance:g}"),
                (g.pit_depth < g.substrate_thickness, "proof_mass_height", g.proof_mass_height,
                 f"small enough that the pit ({g.pit_depth:g} deep) stays inside substrate_thickness = {g.substrate_thickness:g}"),
            ]
        for ok, key, value, allowed in fits:
            _refuse(ok, f"geometry.{key}={value:g} um does not fit: allowed {allowed}")

    # Derived dimensions (um) ---------------------------------------------------------------
    @property
    def has_proof_mass(self) -> bool:
        return self.proof_mass_height > 0

    @property
    def frame_outer_x(self) -> float:
        return self.frame_inner_x + 2 * self.frame_width

    @property
    def frame_outer_y(self) -> float:
        return self.frame_inner_y + 2 * self.frame_width

    @property
    def inner_bar_length(self) -> float:
        """Free length of each inner torsion bar (plate edge to frame)."""
        return 0.5 * (self.frame_inner_y - self.plate_y)

    @property
    def pad_x0(self) -> float:
        """x of the clamp pads' inner edges."""
        return 0.5 * self.frame_outer_x + self.outer_bar_length

    @property
    def pad_y(self) -> float:
        return self.anchor_spacing + self.anchor_size

    @property
    def pit_x(self) -> float:
        return self.proof_mass_x + 2 * self.pit_clearance

    @property
    def pit_y(self) -> float:
        return self.proof_mass_y + 2 * self.pit_clearance

    @property
    def substrate_top(self) -> float:
        """z of the substrate's (and the electrodes') top surface."""
        return -0.5 * self.thickness - self.gap

    @property
    def pit_depth(self) -> float:
        """Depth of the pit under the proof mass, 0 if the proof mass clears the substrate."""
        if not self.has_proof_mass:
            return 0.0
        bottom = -0.5 * self.proof_mass_height - self.pit_clearance
        return max(0.0, self.substrate_top - bottom)

    def replace(self, **changes: float) -> "Geometry":
        unknown = sorted(set(changes) - set(GEOMETRY_KEYS))
        _refuse(not unknown, f"unknown geometry key {unknown[0]!r}; allowed: {', '.join(GEOMETRY_KEYS)}" if unknown else "")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in GEOMETRY_KEYS}


@dataclass(frozen=True)
class Operation:
    """Operating point of the device: damping, drive, electrostatic bias and input rate.

    Parameters
    ----------
    Q1, Q2 : float
        Quality factors of the drive and sense modes (vacuum package: thousands).
    Omega_z_dps : float
        Substrate angular rate Omega_z, degrees per second.
    drive_bias, drive_ac : float
        Volts on the drive electrodes: bias -+ ac sin(Pt) on the +-y sides.
    sense_bias : float or None
        Volts on the sense electrodes; None (the default, or the key left out of the TOML
        file) solves for the bias that tunes the sense mode onto the drive mode (w = 1).
    sigma : float
        Detuning of the drive frequency, P = (1 + sigma) omega1.
    """

    Q1: float = 5000.0
    Q2: float = 5000.0
    Omega_z_dps: float = 100.0
    drive_bias: float = 10.0
    drive_ac: float = 0.1
    sense_bias: float | None = None
    sigma: float = 0.0

    def __post_init__(self) -> None:
        _check_numbers(self, "operation", optional=("sense_bias",))
        for key in ("Q1", "Q2"):
            _refuse(getattr(self, key) > 0, f"operation.{key}={getattr(self, key):g} is not allowed: a quality factor must be > 0")
        for key in ("drive_bias", "drive_ac", "sense_bias"):
            v = getattr(self, key)
            if v is not None:
                _refuse(v >= 0, f"operation.{key}={v:g} is not allowed: a voltage must be >= 0 V")
        _refuse(self.sigma > -1, f"operation.sigma={self.sigma:g} is not allowed: sigma must be > -1")

    @property
    def Omega_z(self) -> float:
        """Substrate rate in rad/s."""
        return math.radians(self.Omega_z_dps)

    def replace(self, **changes: float) -> "Operation":
        unknown = sorted(set(changes) - set(OPERATION_KEYS))
        _refuse(not unknown, f"unknown operation key {unknown[0]!r}; allowed: {', '.join(OPERATION_KEYS)}" if unknown else "")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float | None]:
        return {k: getattr(self, k) for k in OPERATION_KEYS}


GEOMETRY_KEYS: tuple[str, ...] = tuple(f.name for f in fields(Geometry))
OPERATION_KEYS: tuple[str, ...] = tuple(f.name for f in fields(Operation))
_TABLES = {"geometry": GEOMETRY_KEYS, "operation": OPERATION_KEYS}


def _table(data: Mapping[str, Any], name: str, where: str) -> dict[str, float]:
    table = data.get(name, {})
    _refuse(isinstance(table, dict), f"{name} in {where} must be a table [{name}]")
    allowed = _TABLES[name]
    for key, value in table.items():
        _refuse(key in allowed, f"unknown {name} key {key!r} in {where}; allowed: {', '.join(allowed)}")
        _refuse(not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value),
                f"{name}.{key}={value!r} in {where} is not allowed: a finite number is required")
    return dict(table)


def load_toml(path: str | Path) -> tuple[Geometry, Operation]:
    """The geometry and operating point of a TOML file with tables [geometry] and [operation].

    Keys left out keep their defaults; unknown keys, non-numbers, non-positive sizes and parts
    that do not fit are refused with a ParameterError naming the key, value and what is allowed.
    """
    where = repr(str(path))
    data = read_toml(path, "geometry file")
    for key in data:
        _refuse(key in _TABLES, f"unknown table or key {key!r} in {where}; allowed: [geometry], [operation]")
    try:
        return Geometry(**_table(data, "geometry", where)), Operation(**_table(data, "operation", where))
    except ParameterError as exc:
        raise ParameterError(f"{exc} (in {where})") from None


def to_toml(geometry: Geometry, operation: Operation) -> str:
    """The TOML text that `load_toml` reads back to the same geometry and operation."""
    lines = ["# gyroviz device: dimensions in micrometres (see docs/geometry.md)", "[geometry]"]
    lines += [f"{k} = {v!r}" for k, v in geometry.to_dict().items()]
    lines += ["", "[operation]"]
    lines += [f"{k} = {v!r}" for k, v in operation.to_dict().items() if v is not None]
    return "\n".join(lines) + "\n"
