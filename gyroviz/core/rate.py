"""Input-rate profiles omega_z(tau) of the substrate, with their analytic derivatives.

A profile is packed into a float64 vector `packed` that the compiled right-hand sides read
through `rate_at` (kind code first, then the kind's numbers), so one compiled integrator
serves every profile. All values are nondimensional: omega_z = Omega_z / omega1 and
tau = omega1 t; `RateProfile.physical` builds a profile from °/s or rad/s, seconds and Hz.

Kinds (tau0 is where the change begins):

- ``constant``: omega_z = w0.
- ``step``: a smooth step from w0 to w1 over the rise time T (0 to 100 %), a half cosine
  w0 + (w1 - w0) (1 - cos(pi x)) / 2, x = (tau - tau0) / T: its derivative is continuous, so the
  Euler torque has no jump.
- ``ramp``: linear from w0 at tau0 to w1 at tau0 + T, constant outside.
- ``sine``: w0 + A sin(nu (tau - tau0)) from tau0 (w0 before it).
- ``chirp``: w0 + A sin(phase), the angular frequency rising linearly from nu0 to nu1 over
  [tau0, tau0 + T], then held at nu1.
- ``table``: piecewise linear through (tau_k, w_k), constant beyond the ends.

numba's cache of the integrator watches only gyroviz/core/dop853.py: after an edit of
`rate_of`, touch that file so that the integrators are compiled again.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from gyroviz.errors import ParameterError

CONSTANT, STEP, RAMP, SINE, CHIRP, TABLE = range(6)
KINDS = {"constant": CONSTANT, "step": STEP, "ramp": RAMP, "sine": SINE, "chirp": CHIRP, "table": TABLE}
MAX_TABLE = 100_000
MAX_TABLE_BYTES = 16 << 20
PACKED = 8  # the length of every packed profile but a table's
DEG = math.pi / 180.0
# The largest phase nu h of one integrator step for which `rate_at_stage` evaluates a sine by
# series: the first terms it leaves out are then below 1e-20.
SERIES_MAX = 0.005
NO_STEP = (0.0, 0.0, 0.0, 0.0)  # a `step_phase` that prepares nothing


@njit(cache=True)
def rate_at(tau, r):
    """(omega_z, d omega_z / d tau) of the packed profile `r` at `tau`."""
    return rate_of(int(r[0]), tau, r)


# Inlined where it is called with a kind known when compiling: then only that kind's branch is
# left, so that an integrator specialised for one kind pays for no dispatch.
@njit(inline="always")
def rate_of(kind, tau, r):
    """(omega_z, d omega_z / d tau) at `tau` of the profile of `kind` packed in `r` (an array,
    or for every kind but TABLE a tuple of its first `PACKED` values)."""
    if kind == CONSTANT:
        return r[1], 0.0
    if kind == STEP:
        x = (tau - r[3]) / r[4]
        if x <= 0.0:
            return r[1], 0.0
        if x >= 1.0:
            return r[2], 0.0
        d = r[2] - r[1]
        return r[1] + 0.5 * d * (1.0 - math.cos(math.pi * x)), 0.5 * math.pi * d / r[4] * math.sin(math.pi * x)
    if kind == RAMP:
        if tau <= r[3]:
            return r[1], 0.0
        if tau >= r[3] + r[4]:
            return r[2], 0.0
        slope = (r[2] - r[1]) / r[4]
        return r[1] + slope * (tau - r[3]), slope
    if kind == SINE:
        s = tau - r[4]
        if s <= 0.0:
            return r[1], 0.0
        return r[1] + r[2] * math.sin(r[3] * s), r[2] * r[3] * math.cos(r[3] * s)
    if kind == CHIRP:
        # r = [kind, w0, A, nu0, nu1, tau0, T]
        s = tau - r[5]
        if s <= 0.0:
            return r[1], 0.0
        T = r[6]
        k = (r[4] - r[3]) / T
        if s <= T:
            phase = r[3] * s + 0.5 * k * s * s
            nu = r[3] + k * s
        else:
            phase = r[3] * T + 0.5 * k * T * T + r[4] * (s - T)
            nu = r[4]
        return r[1] + r[2] * math.sin(phase), r[2] * nu * math.cos(phase)
    # TABLE: r = [kind, n, tau_0..tau_{n-1}, w_0..w_{n-1}]
    n = int(r[1])
    if tau <= r[2]:
        return r[2 + n], 0.0
    if tau >= r[1 + n]:
        return r[1 + 2 * n], 0.0
    lo, hi = 0, n - 1
    while hi - lo > 1:  # r[2 + lo] < tau < r[2 + hi]
        mid = (lo + hi) // 2
        if r[2 + mid] <= tau:
            lo = mid
        else:
            hi = mid
    t0, t1 = r[2 + lo], r[2 + hi]
    v0, v1 = r[2 + n + lo], r[2 + n + hi]
    slope = (v1 - v0) / (t1 - t0)
    return v0 + slope * (tau - t0), slope


@njit(inline="always")
def step_phase(kind, t, h, r):
    """What the stages of an integrator's step over [t, t + h] share: for a sine whose phase
    changes by at most `SERIES_MAX` over the step, (1, t, sine, cosine) of its phase at t;
    otherwise `NO_STEP`."""
    if kind == SINE and t >= r[4] and abs(r[3] * h) <= SERIES_MAX:
        phase = r[3] * (t - r[4])
        return 1.0, t, math.sin(phase), math.cos(phase)
    return NO_STEP


# Not numba's inline="always" (which copies the IR of every kind's branch into each of a
# step's 15 stages: four times the compile time); LLVM inlines it, and drops the branches of
# the kinds that the integrator does not have.
@njit(cache=True)
def rate_at_stage(kind, tau, r, step):
    """(omega_z, d omega_z / d tau) at `tau`, a stage of the step whose `step_phase` is `step`;
    (0, 0) for a constant-rate model (kind < 0), which reads none.

    The integrator evaluates this for all the stages of a step before the first: the values
    depend on no stage's state, so their arithmetic overlaps with the stages' own instead of
    lengthening each stage's chain of dependent operations. A sine is then summed from the
    phase at the step's start and the series of the phase since, without the library's sine
    and cosine (their values agree to a few units in the last place)."""
    if kind < 0:
        return 0.0, 0.0
    if kind == SINE and step[0] == 1.0:
        x = r[3] * (tau - step[1])
        x2 = x * x
        sx = x + x * x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0))
        cx = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0)))
        return r[1] + r[2] * (step[2] * cx + step[3] * sx), r[2] * r[3] * (step[3] * cx - step[2] * sx)
    return rate_of(kind, tau, r)


@njit(cache=True)
def _evaluate(tau, r, w, dw):
    for i in range(tau.size):
        w[i], dw[i] = rate_at(tau[i], r)


def _number(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ParameterError(f"rate profile: {name}={value!r} is not a number; a finite real number is allowed")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"rate profile: {name}={value!r} is not allowed: a finite real number is required")
    if positive and not value > 0:
        raise ParameterError(f"rate profile: {name}={value!r} is not allowed: it must be > 0")
    if nonnegative and value < 0:
        raise ParameterError(f"rate profile: {name}={value!r} is not allowed: it must be >= 0")
    return value


@dataclass(frozen=True, eq=False)
class RateProfile:
    """A nondimensional input rate omega_z(tau).

    Attributes
    ----------
    kind : str
        One of `KINDS`.
    values : dict
        The kind's numbers by name (nondimensional), as given.
    packed : ndarray
        The vector the compiled code reads (`rate_at`).
    """

    kind: str
    values: dict
    packed: np.ndarray

    def __post_init__(self) -> None:
        if self.kind != "table":
            padded = np.zeros(PACKED)
            padded[:self.packed.size] = self.packed
            object.__setattr__(self, "packed", padded)

    @property
    def code(self) -> int:
        """The kind's code in the packed vector."""
        return KINDS[self.kind]

    # construction -----------------------------------------------------------------------
    @classmethod
    def constant(cls, w0: float) -> RateProfile:
        w0 = _number("w0", w0)
        return cls("constant", {"w0": w0}, np.array([CONSTANT, w0], dtype=float))

    @classmethod
    def step(cls, w0: float, w1: float, rise: float, tau0: float = 0.0) -> RateProfile:
        """Smooth step from w0 to w1 beginning at tau0 and lasting `rise` (> 0)."""
        w0, w1, tau0 = _number("w0", w0), _number("w1", w1), _number("tau0", tau0, nonnegative=True)
        rise = _number("rise", rise)
        if not rise > 0:
            raise ParameterError(f"rate profile: rise time {rise!r} is not allowed: it must be > 0 "
                                 "(the derivative of a jump is not finite)")
        return cls("step", {"w0": w0, "w1": w1, "rise": rise, "tau0": tau0},
                   np.array([STEP, w0, w1, tau0, rise], dtype=float))

    @classmethod
    def ramp(cls, w0: float, w1: float, duration: float, tau0: float = 0.0) -> RateProfile:
        w0, w1, tau0 = _number("w0", w0), _number("w1", w1), _number("tau0", tau0, nonnegative=True)
        duration = _number("duration", duration, positive=True)
        return cls("ramp", {"w0": w0, "w1": w1, "duration": duration, "tau0": tau0},
                   np.array([RAMP, w0, w1, tau0, duration], dtype=float))

    @classmethod
    def sine(cls, amplitude: float, nu: float, w0: float = 0.0, tau0: float = 0.0) -> RateProfile:
        """w0 + amplitude sin(nu (tau - tau0)) from tau0; nu is the angular frequency per tau."""
        a, nu = _number("amplitude", amplitude), _number("nu", nu, positive=True)
        w0, tau0 = _number("w0", w0), _number("tau0", tau0, nonnegative=True)
        return cls("sine", {"w0": w0, "amplitude": a, "nu": nu, "tau0": tau0},
                   np.array([SINE, w0, a, nu, tau0], dtype=float))

    @classmethod
    def chirp(cls, amplitude: float, nu0: float, nu1: float, duration: float, w0: float = 0.0,
              tau0: float = 0.0) -> RateProfile:
        a = _number("amplitude", amplitude)
        nu0, nu1 = _number("nu0", nu0, positive=True), _number("nu1", nu1, positive=True)
        duration = _number("duration", duration, positive=True)
        w0, tau0 = _number("w0", w0), _number("tau0", tau0, nonnegative=True)
        return cls("chirp", {"w0": w0, "amplitude": a, "nu0": nu0, "nu1": nu1, "duration": duration,
                             "tau0": tau0},
                   np.array([CHIRP, w0, a, nu0, nu1, tau0, duration], dtype=float))

    @classmethod
    def table(cls, tau, w) -> RateProfile:
        """Piecewise linear through the points (tau_k, w_k); tau strictly increasing."""
        tau = np.asarray(tau, dtype=float).ravel()
        w = np.asarray(w, dtype=float).ravel()
        if tau.size != w.size:
            raise ParameterError(f"rate table: {tau.size} times but {w.size} rates; one rate per time is required")
        if not 2 <= tau.size <= MAX_TABLE:
            raise ParameterError(f"rate table: {tau.size} points is not allowed: 2 to {MAX_TABLE} are")
        for name, a in (("time", tau), ("rate", w)):
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise ParameterError(f"rate table: {name} {float(a[bad[0]])!r} in row {bad[0] + 1} is not allowed: "
                                     "finite numbers are required")
        steps = np.diff(tau)
        if np.any(steps <= 0):
            i = int(np.flatnonzero(steps <= 0)[0])
            raise ParameterError(f"rate table: time {float(tau[i + 1])!r} in row {i + 2} does not follow "
                                 f"{float(tau[i])!r} in row {i + 1}; the times must increase strictly")
        packed = np.concatenate([[TABLE, tau.size], tau, w])
        return cls("table", {"tau": tau.tolist(), "w": w.tolist()}, packed)

    @classmethod
    def from_spec(cls, spec: dict) -> RateProfile:
        """A profile from a mapping ``{"kind": ..., name: value, ...}`` (nondimensional)."""
        spec = dict(spec)
        kind = spec.pop("kind", None)
        makers: dict[str, Callable[..., RateProfile]] = {
            "constant": cls.constant, "step": cls.step, "ramp": cls.ramp, "sine": cls.sine,
            "chirp": cls.chirp, "table": cls.table}
        if kind not in makers:
            raise ParameterError(f"rate profile: kind={kind!r} is not allowed; allowed: {', '.join(makers)}")
        if kind in ("step", "ramp"):
            spec.setdefault("w0", 0.0)  # a change from rest
        try:
            return makers[kind](**spec)
        except TypeError as exc:
            raise ParameterError(f"rate profile {kind!r}: {exc}") from None

    # evaluation ------------------------------------------------------------------------
    def evaluate(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """(omega_z, d omega_z / d tau) at the times `tau`."""
        t = np.ascontiguousarray(np.asarray(tau, dtype=float).ravel())
        w, dw = np.empty_like(t), np.empty_like(t)
        _evaluate(t, self.packed, w, dw)
        shape = np.shape(tau)
        return w.reshape(shape), dw.reshape(shape)

    def __call__(self, tau):
        return self.evaluate(tau)[0]

    def derivative(self, tau):
        return self.evaluate(tau)[1]

    def psi(self, tau) -> np.ndarray:
        """The substrate's yaw psi(tau) = integral of omega_z from 0 (rad), on the ascending
        grid `tau` (trapezoids with the derivative's end correction: 4th order)."""
        tau = np.asarray(tau, dtype=float)
        w, dw = self.evaluate(tau)
        h = np.diff(tau)
        pieces = 0.5 * h * (w[1:] + w[:-1]) + h * h / 12.0 * (dw[:-1] - dw[1:])
        return np.concatenate([[0.0], np.cumsum(pieces)]) + (w[0] * tau[0] if tau.size else 0.0)

    def psi_columns(self, tau, carry: tuple | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
        """(omega_z, d omega_z / d tau, psi) on the ascending times `tau` that follow on from
        `carry` (the last sample's ``(tau, omega_z, d omega_z, psi)``; None: `tau` starts the run),
        and the carry for the next piece. Piece by piece the values are bit-equal to
        `evaluate` and `psi` of the whole grid (the same products, summed in the same order),
        so a run written as it streams records the yaw its replay computes."""
        tau = np.asarray(tau, dtype=float)
        w, dw = self.evaluate(tau)
        if not tau.size:
            return w, dw, np.empty(0), carry  # type: ignore[return-value]
        if carry is None:
            t_all, w_all, dw_all, start = tau, w, dw, float(w[0] * tau[0])
        else:
            t_all, w_all, dw_all = (np.concatenate([[c], a]) for c, a in zip(carry[:3], (tau, w, dw)))
            start = carry[3]
        h = np.diff(t_all)
        pieces = 0.5 * h * (w_all[1:] + w_all[:-1]) + h * h / 12.0 * (dw_all[:-1] - dw_all[1:])
        psi = np.cumsum(np.concatenate([[start], pieces]))
        if carry is not None:
            psi = psi[1:]
        return w, dw, psi, (float(tau[-1]), float(w[-1]), float(dw[-1]), float(psi[-1]))

    @property
    def extent(self) -> tuple[float, float]:
        """The least and greatest omega_z the profile takes."""
        v = self.values
        if self.kind == "constant":
            lo = hi = v["w0"]
        elif self.kind in ("step", "ramp"):
            lo, hi = min(v["w0"], v["w1"]), max(v["w0"], v["w1"])
        elif self.kind in ("sine", "chirp"):
            lo, hi = v["w0"] - abs(v["amplitude"]), v["w0"] + abs(v["amplitude"])
        else:
            lo, hi = min(v["w"]), max(v["w"])
        return lo, hi

    @property
    def max_abs(self) -> float:
        lo, hi = self.extent
        return max(abs(lo), abs(hi))

    def to_dict(self) -> dict:
        return {"kind": self.kind, **self.values}

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.values.items() if k not in ("tau", "w"))
        if self.kind == "table":
            inner = f"{len(self.values['tau'])} points"
        return f"RateProfile.{self.kind}({inner})"

    # physical units ----------------------------------------------------------------------
    @classmethod
    def physical(cls, kind: str, omega1: float, *, unit: str = "deg/s", **values: float) -> RateProfile:
        """A profile from physical values: rates in `unit` ("deg/s" or "rad/s"), times in
        seconds (``t0``, ``rise``, ``duration``), frequencies in Hz (``freq``, ``freq0``,
        ``freq1``); omega1 (rad/s) maps them to omega_z and tau."""
        omega1 = _number("omega1", omega1, positive=True)
        units = {"deg/s": DEG, "rad/s": 1.0}
        if unit not in units:
            raise ParameterError(f"rate unit {unit!r} is not allowed; allowed: {', '.join(units)}")
        to_w = units[unit] / omega1
        spec: dict = {"kind": kind}
        for name, value in values.items():
            if name in ("w0", "w1", "amplitude"):
                spec[name] = _number(name, value) * to_w
            elif name in ("t0", "rise", "duration"):
                spec["tau0" if name == "t0" else name] = _number(name, value) * omega1
            elif name in ("freq", "freq0", "freq1"):
                spec[{"freq": "nu", "freq0": "nu0", "freq1": "nu1"}[name]] = \
                    2.0 * math.pi * _number(name, value) / omega1
            else:
                raise ParameterError(f"rate profile: {name!r} is not a physical value; allowed: w0, w1, "
                                     "amplitude (rate), t0, rise, duration (s), freq, freq0, freq1 (Hz)")
        return cls.from_spec(spec)


def read_table(path: str | Path, omega1: float, *, unit: str = "deg/s") -> RateProfile:
    """A piecewise-linear profile from a CSV (two columns: t in s, rate in `unit`; an optional
    header line) or a TOML file (``t = [...]``, ``rate = [...]``, optional ``unit = "..."``)."""
    path = Path(path)
    if path.suffix.lower() == ".toml":
        from gyroviz.tomlfile import read_toml

        data = read_toml(path, "rate table")
        data = data.get("rate", data) if isinstance(data.get("rate"), dict) else data
        unit = data.get("unit", unit)
        if "t" not in data or "rate" not in data:
            raise ParameterError(f"rate table {str(path)!r}: arrays t (s) and rate are required")
        t, w = data["t"], data["rate"]
        if not isinstance(t, list) or not isinstance(w, list):
            raise ParameterError(f"rate table {str(path)!r}: t and rate must be arrays of numbers")
        try:
            t = np.array(t, dtype=float)
            w = np.array(w, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"rate table {str(path)!r}: t and rate must be arrays of numbers") from None
    else:
        if path.exists() and (not path.is_file() or path.stat().st_size > MAX_TABLE_BYTES):
            raise ParameterError(f"rate table {str(path)!r} is not allowed: a regular file of at most "
                                 f"{MAX_TABLE_BYTES >> 20} MiB is required")
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise ParameterError(f"rate table {str(path)!r} does not exist") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ParameterError(f"rate table {str(path)!r} cannot be read: {exc}") from None
        rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].lstrip().startswith("#")]
        if rows and not _is_number(rows[0][0]):
            rows = rows[1:]  # a header
        t_list, w_list = [], []
        for i, row in enumerate(rows, 1):
            if len(row) < 2 or not _is_number(row[0]) or not _is_number(row[1]):
                raise ParameterError(f"rate table {str(path)!r}: row {i} {row!r} is not two numbers (t, rate)")
            t_list.append(float(row[0]))
            w_list.append(float(row[1]))
        t, w = np.array(t_list), np.array(w_list)
    if unit not in ("deg/s", "rad/s"):
        raise ParameterError(f"rate table {str(path)!r}: unit {unit!r} is not allowed; allowed: deg/s, rad/s")
    scale = (DEG if unit == "deg/s" else 1.0) / omega1
    try:
        RateProfile.table(t, w)  # faults in the file's own units (s), before scaling
    except ParameterError as exc:
        raise ParameterError(str(exc).replace("rate table:", f"rate table {str(path)!r}: t [s] and rate:", 1)
                             .replace("time ", "t ", 1)) from None
    return RateProfile.table(t * omega1, w * scale)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
