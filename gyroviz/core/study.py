"""Parameter studies: grids over any parameters and the quantities computed at each point.

A study is a `StudySpec`: base parameters, one to three `Axis` (linear or logarithmic), the
quantity groups to compute and the solver settings. Its points are numbered in C order over
the axes with sigma (if it is an axis) last, so consecutive points lie on one sigma line:
the slow-flow branches of a run of them come from one `frequency_response` call.

Quantity groups
---------------
states
    From the slow flow's steady states (cheap): how many steady states and how many stable
    at each point, the largest and smallest stable amplitudes, and per sigma line the folds
    (the multi-valued interval) and the Hopf points.
transient
    From one integration of the full model per point, from the point's initial state:
    steady amplitudes, settling time, peak overshoot and the class settled / settling /
    modulated (`classify`); a still-settling run is continued up to `run_on` times.
basin
    The slow flow from the point's initial state (phi0, theta0, ...) until it settles: which
    stable steady state it ends on (0 = the lowest a1), or -1 if it stays modulated.

`compute_batch` evaluates a run of points and returns plain arrays, so any executor (a plain
loop, threads, Dask workers on other machines) can run it.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from gyroviz.core import modulation as mod
from gyroviz.core.params import PARAM_NAMES, Params, parse_value
from gyroviz.core.simulate import simulate
from gyroviz.core.slowflow import integrate_states
from gyroviz.core.steady import drift, harmonic_envelope, settle_tau, steady_state
from gyroviz.errors import GyrovizError, ParameterError

# "c" sets both dampings; omega1 only maps tau to seconds, so it is no study axis
AXIS_NAMES: tuple[str, ...] = (*tuple(n for n in PARAM_NAMES if n != "omega1"), "c")
SCALES = ("linear", "log")
GROUPS = ("states", "transient", "basin")
MAX_AXES = 3
MAX_POINTS = 2_000_000
# transient classes (int8 codes in the results)
SETTLED, SETTLING, MODULATED, FAILED = 0, 1, 2, 3
CLASSES = ("settled", "settling", "modulated", "failed")
INITIAL = ("phi0", "dphi0", "theta0", "dtheta0")


@dataclass(frozen=True)
class Axis:
    """One grid axis: `points` values of parameter `name` from `start` to `stop`."""

    name: str
    start: float
    stop: float
    points: int
    scale: str = "linear"

    @property
    def values(self) -> np.ndarray:
        if self.points == 1:
            return np.array([self.start])
        if self.scale == "log":
            return np.geomspace(self.start, self.stop, self.points)
        return np.linspace(self.start, self.stop, self.points)

    def text(self) -> str:
        return f"{self.name}={self.start!r}:{self.stop!r}:{self.points}" + (":log" if self.scale == "log" else "")


def parse_axis(text: str) -> Axis:
    """An `Axis` from ``NAME=START:STOP:POINTS[:log|:linear]`` (or ``NAME=VALUE`` for one point)."""
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ParameterError(f"axis {text!r} is not NAME=START:STOP:POINTS[:log]; e.g. sigma=-3e-4:3e-4:61")
    fields_ = [f.strip() for f in rest.split(":")]
    scale = "linear"
    if fields_ and fields_[-1] in SCALES:
        scale = fields_.pop()
    if len(fields_) == 1 and fields_[0]:
        fields_ = [fields_[0], fields_[0], "1"]
    if len(fields_) != 3:
        raise ParameterError(f"axis {text!r} is not NAME=START:STOP:POINTS[:log]; e.g. c=1e-5:5e-5:21:log")
    start, stop = (parse_value(f"axis {name} start" if i == 0 else f"axis {name} stop", v)
                   for i, v in enumerate(fields_[:2]))
    try:
        points = int(fields_[2])
    except ValueError:
        raise ParameterError(f"axis {text!r}: the number of points {fields_[2]!r} is not a whole number >= 1") from None
    return make_axis(name, start, stop, points, scale)


def make_axis(name: str, start: float, stop: float, points: int, scale: str = "linear") -> Axis:
    """A checked `Axis` (names, point count and log scale; the domain is checked by `StudySpec`)."""
    if name not in AXIS_NAMES:
        raise ParameterError(f"unknown study parameter {name!r}; allowed: {', '.join(AXIS_NAMES)}")
    if scale not in SCALES:
        raise ParameterError(f"axis {name}: scale {scale!r} is not allowed; allowed: {', '.join(SCALES)}")
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 1:
        raise ParameterError(f"axis {name}: {points!r} points is an empty axis; a whole number >= 1 is allowed")
    if points > 1 and start == stop:
        raise ParameterError(f"axis {name}={start!r}:{stop!r}:{points} is empty: start equals stop; "
                             "give a range or a single point")
    for v in (start, stop):
        if not math.isfinite(v):
            raise ParameterError(f"axis {name}: {v!r} is not finite; a finite real number is allowed")
    if scale == "log" and not (start > 0 and stop > 0):
        raise ParameterError(f"axis {name}={start!r}:{stop!r}:{points}:log is not allowed: "
                             "a logarithmic axis needs start > 0 and stop > 0")
    return Axis(name, float(start), float(stop), int(points), scale)


@dataclass(frozen=True)
class Solver:
    """Settings of the transient and basin integrations.

    tau_end None means 16 / min(c1, c2) per point (8 decay times of the slowest mode's
    amplitude), at least 2e5 and at most 4e6, in whole drive periods.
    """

    model: str = "cubic"
    tau_end: float | None = None
    samples_per_period: int = 8
    rtol: float = 1e-10
    atol: float = 1e-14
    fit_periods: int = 200
    run_on: int = 3
    tolerance: float = 0.01


@dataclass(frozen=True)
class StudySpec:
    """What a study computes: `base` parameters, `axes`, quantity `groups`, `solver`."""

    base: Params
    axes: tuple[Axis, ...]
    groups: tuple[str, ...] = ("states",)
    solver: Solver = field(default_factory=Solver)
    preset: str = ""

    def __post_init__(self) -> None:
        if not 1 <= len(self.axes) <= MAX_AXES:
            raise ParameterError(f"{len(self.axes)} axes are not allowed: a study has 1 to {MAX_AXES} axes")
        names = [a.name for a in self.axes]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ParameterError(f"axis {dup[0]!r} is given twice; each parameter may be one axis")
        if "c" in names and ({"c1", "c2"} & set(names)):
            raise ParameterError("axis 'c' sets c1 and c2 together; it is not allowed beside a c1 or c2 axis")
        bad = [g for g in self.groups if g not in GROUPS]
        if bad or not self.groups:
            raise ParameterError(f"quantities {bad[0] if bad else ''!r} not allowed; allowed: {', '.join(GROUPS)}")
        if self.npoints > MAX_POINTS:
            raise ParameterError(f"a grid of {self.npoints} points is not allowed: at most {MAX_POINTS}")
        s = self.solver
        if s.tau_end is not None and not (math.isfinite(s.tau_end) and s.tau_end > 0):
            raise ParameterError(f"tau_end={s.tau_end!r} is not allowed: a finite number > 0")
        if s.model not in ("cubic", "exact"):
            raise ParameterError(f"model={s.model!r} is not allowed; allowed: cubic, exact")
        if not (isinstance(s.run_on, int) and s.run_on >= 0):
            raise ParameterError(f"run_on={s.run_on!r} is not allowed: a whole number >= 0")
        self._check_domain()

    # grid ------------------------------------------------------------------------------
    @property
    def order(self) -> tuple[Axis, ...]:
        """The axes in storage order: sigma last, the others as given."""
        return tuple([a for a in self.axes if a.name != "sigma"] + [a for a in self.axes if a.name == "sigma"])

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.points for a in self.order)

    @property
    def npoints(self) -> int:
        return int(np.prod([a.points for a in self.axes]))

    @property
    def line_length(self) -> int:
        """Points per sigma line (1 without a sigma axis)."""
        return self.order[-1].points if self.order[-1].name == "sigma" else 1

    def coordinates(self, index: np.ndarray) -> dict[str, np.ndarray]:
        """Axis values at flat point indices."""
        idx = np.unravel_index(np.asarray(index), self.shape)
        return {a.name: a.values[i] for a, i in zip(self.order, idx)}

    def changes(self, values: dict[str, float]) -> dict[str, float]:
        out: dict[str, float] = {}
        for name, v in values.items():
            if name == "c":
                out["c1"] = out["c2"] = float(v)
            else:
                out[name] = float(v)
        names = set(out)
        # j2 and j4 fix j3 for a rigid plate: an axis on either carries j3 along
        if names & {"j2", "j4"} and "j3" not in names:
            j2, j4 = out.get("j2", self.base.j2), out.get("j4", self.base.j4)
            if j4 - 2 * j2 != 0:
                out["j3"] = 1.0 - j4 / (j4 - 2.0 * j2)
        return out

    def params_at(self, index: int) -> Params:
        coords = self.coordinates(np.array([index]))
        return self.base.replace(**self.changes({k: float(v[0]) for k, v in coords.items()}))

    def _check_domain(self) -> None:
        # each axis alone against the base, then every point: one line naming the value
        for a in self.axes:
            for v in a.values:
                try:
                    self.base.replace(**self.changes({a.name: float(v)}))
                except ParameterError as exc:
                    raise ParameterError(f"axis {a.text()} leaves the valid domain at {a.name}={float(v)!r}: "
                                         f"{exc}") from None
        if len(self.axes) > 1 and self.npoints <= 200_000:
            for i in range(self.npoints):
                try:
                    self.params_at(i)
                except ParameterError as exc:
                    where = ", ".join(f"{k}={float(v[0])!r}" for k, v in self.coordinates(np.array([i])).items())
                    raise ParameterError(f"the grid leaves the valid domain at {where}: {exc}") from None

    # serialisation ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {"preset": self.preset, "base": self.base.to_dict(), "axes": [asdict(a) for a in self.axes],
                "groups": list(self.groups), "solver": asdict(self.solver)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StudySpec:
        return cls(Params.from_dict(d["base"]), tuple(make_axis(**a) for a in d["axes"]), tuple(d["groups"]),
                   Solver(**d["solver"]), d.get("preset", ""))


# result variables ---------------------------------------------------------------------------
# name: (group, dtype, per "point" or per sigma "line", description)
VARIABLES: dict[str, tuple[str, str, str, str]] = {
    "n_steady": ("states", "int8", "point", "number of steady states of the slow flow"),
    "n_stable": ("states", "int8", "point", "number of stable steady states"),
    "a1_stable_max": ("states", "float64", "point", "largest a1 of the stable steady states (rad)"),
    "a2_stable_max": ("states", "float64", "point", "a2 of that state (rad)"),
    "a1_stable_min": ("states", "float64", "point", "smallest a1 of the stable steady states (rad)"),
    "a2_stable_min": ("states", "float64", "point", "a2 of that state (rad)"),
    "n_folds": ("states", "int8", "line", "fold points of the response curve over sigma"),
    "fold_sigma_min": ("states", "float64", "line", "lowest fold sigma: the multi-valued interval starts"),
    "fold_sigma_max": ("states", "float64", "line", "highest fold sigma: the multi-valued interval ends"),
    "n_hopf": ("states", "int8", "line", "Hopf points in the sigma range"),
    "hopf_sigma_min": ("states", "float64", "line", "lowest Hopf sigma"),
    "hopf_sigma_max": ("states", "float64", "line", "highest Hopf sigma"),
    "a1": ("transient", "float64", "point", "full model: first-harmonic amplitude of phi at the end (rad)"),
    "a2": ("transient", "float64", "point", "full model: first-harmonic amplitude of theta at the end (rad)"),
    "settle_tau": ("transient", "float64", "point",
                   "tau after which both amplitudes stay within the tolerance of their end values"),
    "peak_a1": ("transient", "float64", "point", "largest per-period amplitude of phi"),
    "peak_a2": ("transient", "float64", "point", "largest per-period amplitude of theta"),
    "overshoot": ("transient", "float64", "point", "max(peak_a1/a1, peak_a2/a2) - 1"),
    "class": ("transient", "int8", "point", "0 settled, 1 still settling, 2 modulated, 3 failed"),
    "attractor": ("transient", "int8", "point",
                  "stable steady state the full model ends on (0 = lowest a1), -1 none"),
    "tau_run": ("transient", "float64", "point", "tau integrated (runs on included)"),
    "nfev": ("transient", "int64", "point", "right-hand-side evaluations"),
    "basin": ("basin", "int8", "point", "stable steady state the slow flow ends on (0 = lowest a1), -1 none"),
    "basin_a1": ("basin", "float64", "point", "a1 the slow flow ends on"),
}
MISSING = {"float64": np.nan, "int8": -1, "int64": -1}


def variables(spec: StudySpec) -> dict[str, tuple[str, str, str, str]]:
    """The result variables of the spec's groups (line variables only with a sigma axis)."""
    has_sigma = spec.order[-1].name == "sigma"
    return {k: v for k, v in VARIABLES.items() if v[0] in spec.groups and (v[2] == "point" or has_sigma)}


@dataclass
class BatchResult:
    """Values of one batch: `index` (flat point indices), `point` and `line` variable arrays."""

    index: np.ndarray
    point: dict[str, np.ndarray]
    lines: np.ndarray
    line: dict[str, np.ndarray]
    errors: list[str] = field(default_factory=list)


# steady states --------------------------------------------------------------------------------
def _key(p: Params) -> tuple:
    """The parameters that fix the steady states (not sigma, not the initial state)."""
    return tuple(getattr(p, n) for n in PARAM_NAMES if n not in INITIAL and n != "sigma")


@lru_cache(maxsize=256)
def _line_states(key: tuple, sigmas: tuple[float, ...]):
    from gyroviz.core.response import frequency_response

    names = [n for n in PARAM_NAMES if n not in INITIAL and n != "sigma"]
    p = Params(**dict(zip(names, key)))
    if p.f0 == 0:  # undriven: rest is the one steady state, stable if damped
        return None
    return frequency_response(p, np.array(sigmas), backbone=False)


@lru_cache(maxsize=1024)
def _point_states(key: tuple, sigma: float) -> np.ndarray | None:
    """Stable steady states at one sigma by the polynomial route alone (no curve tracing:
    about a millisecond), or None where it does not apply (j4 != 0)."""
    from gyroviz.core import continuation as cont
    from gyroviz.core import polynomial
    from gyroviz.core.response import stability

    names = [n for n in PARAM_NAMES if n not in INITIAL and n != "sigma"]
    p = Params(**dict(zip(names, key)))
    if p.f0 == 0:
        return None
    P = cont.Problem.make(p)
    if not polynomial.applicable(P.q0):
        return None
    s = np.array([sigma])
    row, x = polynomial.steady_states(P.q(s), P.a_s**2)
    x, ok = cont.newton(P, x, s[row], iters=6)
    x = x[ok]
    if len(x):  # a double root near a fold comes out twice
        keep = [i for i in range(len(x)) if not any(np.linalg.norm(x[i] - x[j]) < 1e-7 * P.a_s for j in range(i))]
        x = x[keep]
    x = x[stability(x, P.q(s[:1].repeat(len(x)))) < 0]
    a1 = 2 * np.hypot(x[:, 0], x[:, 1])
    return x[np.argsort(a1, kind="stable")]


def stable_states(p: Params) -> np.ndarray:
    """Stable steady states (x (k, 4), sorted by a1) of the slow flow at p."""
    quick = _point_states(_key(p), p.sigma)
    if quick is not None:
        return quick
    br = _line_states(_key(p), (p.sigma,))
    if br is None:
        return np.zeros((1, 4)) if min(p.c1, p.c2) > 0 else np.empty((0, 4))
    sel = br.stable & (br.sigma == p.sigma)
    A1 = 0.5 * br.a1[sel] * np.exp(-1j * br.Psi1[sel])
    A2 = 0.5 * br.a2[sel] * np.exp(-1j * br.Psi2[sel])
    x = np.stack([A1.real, A1.imag, A2.real, A2.imag], axis=-1)
    return x[np.argsort(br.a1[sel], kind="stable")]


def _nearest_stable(p: Params, x: np.ndarray, scale: float, tol: float) -> int:
    """Index of the stable steady state within tol * scale of slow-flow state x, or -1."""
    xs = stable_states(p)
    if len(xs) == 0:
        return -1
    d = np.linalg.norm(xs - x, axis=-1)
    k = int(np.argmin(d))
    return k if d[k] <= tol * max(float(np.linalg.norm(xs[k])), scale) else -1


def _slow_horizon(p: Params) -> float:
    return 60.0 / max(min(p.c1, p.c2), 1e-7)


def settle_slow_flow(p: Params, x0: np.ndarray, tol: float = 1e-3) -> tuple[np.ndarray, bool]:
    """Integrate the slow flow from x0 over 60 / min(c); (end state, whether it came to rest:
    its amplitudes moved by less than `tol`, relative, over the last sixth)."""
    q = mod.coefficients(p)
    H = _slow_horizon(p)
    tau = np.linspace(0.0, H, 601)
    x, _ = integrate_states(q, x0, tau)
    a1, a2, _, _ = mod.polar(x[-101:])
    amp = max(float(np.max(np.hypot(a1, a2))), 1e-300)
    moved = max(np.ptp(a1), np.ptp(a2)) / amp
    return x[-1], bool(moved < tol)


# the groups ---------------------------------------------------------------------------------------
def _states(spec: StudySpec, index: np.ndarray, out: dict, lines: np.ndarray, line_out: dict) -> None:
    L = spec.line_length
    ends = (spec.order[-1].values[0], spec.order[-1].values[-1]) if "n_folds" in line_out else ()
    for li, line in enumerate(lines):
        idx = np.arange(line * L, (line + 1) * L) if L > 1 else np.array([line])
        idx = idx[np.isin(idx, index)]
        p = spec.params_at(int(idx[0]))
        sig = np.asarray(spec.coordinates(idx).get("sigma", np.full(len(idx), p.sigma)), dtype=float)
        # with the axis ends asked too, the folds and Hopf points are those of the whole line
        # whichever part of it the batch holds
        br = _line_states(_key(p), tuple(sorted(set(float(s) for s in sig) | set(float(e) for e in ends))))
        pos = np.searchsorted(index, idx)
        if br is None:  # undriven
            out["n_steady"][pos] = 1
            out["n_stable"][pos] = 1 if min(p.c1, p.c2) > 0 else 0
            for k in ("a1_stable_max", "a2_stable_max", "a1_stable_min", "a2_stable_min"):
                out[k][pos] = 0.0
            continue
        for j, s in zip(pos, sig):
            m = br.sigma == s
            st = m & br.stable
            out["n_steady"][j] = int(m.sum())
            out["n_stable"][j] = int(st.sum())
            if st.any():
                a1, a2 = br.a1[st], br.a2[st]
                hi, lo = int(np.argmax(a1)), int(np.argmin(a1))
                out["a1_stable_max"][j], out["a2_stable_max"][j] = a1[hi], a2[hi]
                out["a1_stable_min"][j], out["a2_stable_min"][j] = a1[lo], a2[lo]
        if "n_folds" in line_out:
            mv = br.multivalued()
            line_out["n_folds"][li] = sum(len(c.fold) for c in br.curves)
            line_out["fold_sigma_min"][li], line_out["fold_sigma_max"][li] = mv if mv else (np.nan, np.nan)
            line_out["n_hopf"][li] = len(br.hopf)
            if len(br.hopf):
                line_out["hopf_sigma_min"][li], line_out["hopf_sigma_max"][li] = br.hopf[0, 0], br.hopf[-1, 0]


def run_length(p: Params, solver: Solver) -> float:
    """The transient's run length in tau: whole drive periods, so a run can be continued."""
    T = solver.tau_end if solver.tau_end is not None else min(max(16.0 / max(min(p.c1, p.c2), 1e-9), 2e5), 4e6)
    return math.ceil(T / p.drive_period * (1 - 1e-12)) * p.drive_period


@dataclass(frozen=True)
class Transient:
    """The full model from a point's initial state: end amplitudes, settling, class."""

    a1: float
    a2: float
    settle_tau: float
    peak_a1: float
    peak_a2: float
    overshoot: float
    cls: int
    attractor: int
    tau_run: float
    nfev: int


def transient(p: Params, solver: Solver) -> Transient:
    """Simulate p from its initial state for `run_length`, classify the end, and continue a
    still-settling run (up to `solver.run_on` more runs of the same length).

    The first run is exactly ``simulate(p, run_length(p, solver), model=..., samples_per_period=
    ..., rtol=..., atol=...)``, and the amplitudes are its first-harmonic fit over the last
    `fit_periods` periods, as `Run.steady_state` makes it.
    """
    T = run_length(p, solver)
    spp = solver.samples_per_period
    taus, a1s, a2s = [], [], []
    nfev = 0
    offset = 0.0
    start = p
    for k in range(solver.run_on + 1):  # noqa: B007  (k, read after the loop: the runs taken on)
        run = simulate(start, T, model=solver.model, samples_per_period=spp, rtol=solver.rtol, atol=solver.atol,
                       progress=False)
        nfev += run.stats.nfev
        env = harmonic_envelope(run.tau, run.phi, run.theta, p.p, spp)
        taus.append(env.tau + offset)
        a1s.append(env.a1)
        a2s.append(env.a2)
        # what `run.steady_state` computes, on the envelope already at hand
        ss = steady_state(run.tau, run.phi, run.theta, p.p, spp, min(solver.fit_periods, len(env.tau)),
                          solver.tolerance, envelope=env)
        a1, a2, Psi1, Psi2 = ss.a1, ss.a2, ss.Psi1, ss.Psi2
        offset += run.tau[-1]
        tau_e, a1_e, a2_e = np.concatenate(taus), np.concatenate(a1s), np.concatenate(a2s)
        cls, att = classify(p, a1, a2, Psi1, Psi2, a1_e, a2_e, solver.tolerance)
        # settled also by the rule of `steady_state`: within the tolerance over the last quarter
        # (a run that only just arrived is still settling, and runs on)
        if cls == SETTLED and not all(drift(tau_e, a_e, a) <= solver.tolerance for a_e, a in ((a1_e, a1), (a2_e, a2))):
            cls = SETTLING
        if cls != SETTLING:
            break
        start = p.replace(phi0=run.phi[-1], dphi0=run.dphi[-1], theta0=run.theta[-1], dtheta0=run.dtheta[-1])
    if k == 0:  # one run: exactly what `Run.steady_state` says
        t1, t2 = ss.settle_tau_phi, ss.settle_tau_theta
    else:  # the same rule over the runs joined
        t1, t2 = (settle_tau(tau_e, a_e, a, solver.tolerance)
                  if drift(tau_e, a_e, a) <= solver.tolerance else math.nan
                  for a_e, a in ((a1_e, a1), (a2_e, a2)))
    st = max(t1, t2) if not (math.isnan(t1) or math.isnan(t2)) else math.nan
    pk1, pk2 = float(a1_e.max()), float(a2_e.max())
    over = max(pk1 / a1 if a1 > 0 else math.nan, pk2 / a2 if a2 > 0 else math.nan) - 1.0
    return Transient(a1, a2, st, pk1, pk2, over, cls, att, offset, nfev)


def classify(p: Params, a1: float, a2: float, Psi1: float, Psi2: float, env_a1: np.ndarray,
             env_a2: np.ndarray, tolerance: float = 0.01) -> tuple[int, int]:
    """Settled, still settling or modulated, and the stable steady state it ends on.

    Settled: the per-period amplitudes vary by less than `tolerance` over the last tenth of
    the run and the end state lies within `tolerance` of a stable steady state of the slow
    flow (`transient` also asks the rule of `steady_state`: within `tolerance` over the last
    quarter). Otherwise the slow flow is continued from the end state (amplitudes and phases):
    if it comes to rest on a stable steady state the run is still settling (a slow transient,
    near a fold say), else it is modulated (past a Hopf point, or no stable state).
    """
    n = max(len(env_a1) // 10, 2)
    w1, w2 = env_a1[-n:], env_a2[-n:]
    amp = max(math.hypot(a1, a2), 1e-300)
    varies = max(np.ptp(w1), np.ptp(w2)) / amp
    A1, A2 = 0.5 * a1 * np.exp(-1j * Psi1), 0.5 * a2 * np.exp(-1j * Psi2)
    x = np.array([A1.real, A1.imag, A2.real, A2.imag])
    scale = 0.5 * tolerance * max(float(env_a1.max()), float(env_a2.max()))
    k = _nearest_stable(p, x, scale, tolerance)
    if varies < tolerance and k >= 0:
        return SETTLED, k
    try:
        x_end, rest = settle_slow_flow(p, x)
    except GyrovizError:
        return MODULATED, -1
    k = _nearest_stable(p, x_end, scale, tolerance) if rest else -1
    return (SETTLING, k) if k >= 0 else (MODULATED, -1)


def _transient(spec: StudySpec, index: np.ndarray, out: dict, errors: list) -> None:
    for j, i in enumerate(index):
        p = spec.params_at(int(i))
        try:
            r = transient(p, spec.solver)
        except GyrovizError as exc:  # an escape over the barrier is an answer too
            out["class"][j] = FAILED
            errors.append(f"point {int(i)}: {exc}")
            continue
        for name in ("a1", "a2", "settle_tau", "peak_a1", "peak_a2", "overshoot", "attractor", "tau_run", "nfev"):
            out[name][j] = getattr(r, name)
        out["class"][j] = r.cls


def _basin(spec: StudySpec, index: np.ndarray, out: dict, errors: list) -> None:
    for j, i in enumerate(index):
        p = spec.params_at(int(i))
        A1, A2 = mod.initial_amplitudes(p)
        x0 = np.array([A1.real, A1.imag, A2.real, A2.imag])
        try:
            x, rest = settle_slow_flow(p, x0)
        except GyrovizError as exc:
            errors.append(f"point {int(i)}: {exc}")
            continue
        a1 = float(2 * math.hypot(x[0], x[1]))
        out["basin_a1"][j] = a1
        out["basin"][j] = _nearest_stable(p, x, 1e-3 * p.f0 / max(min(p.c1, p.c2), 1e-9), 0.01) if rest else -1


_SPECS: dict[str, StudySpec] = {}
_SPECS_LOCK = threading.Lock()


def spec_from_dict(d: dict[str, Any]) -> StudySpec:
    """`StudySpec.from_dict`, built and checked once per process: a worker receives the study
    as a plain dict with every batch, and checking every grid point each time (tens of
    milliseconds for a large grid, under the GIL) would cost more than the batch's work."""
    key = json.dumps(d, sort_keys=True)
    with _SPECS_LOCK:
        spec = _SPECS.get(key)
    if spec is None:
        spec = StudySpec.from_dict(d)
        with _SPECS_LOCK:
            if len(_SPECS) >= 8:
                _SPECS.clear()
            _SPECS[key] = spec
    return spec


def compute_batch(spec: StudySpec | dict, index: Sequence[int] | np.ndarray) -> BatchResult:
    """Every chosen quantity at the flat point indices `index` (ascending).

    Line variables (folds and Hopf points over a sigma line) are reported by the batch that
    holds the line's first point.
    """
    if isinstance(spec, dict):
        spec = spec_from_dict(spec)
    index = np.asarray(index, dtype=np.int64)
    var = variables(spec)
    L = spec.line_length
    lines = np.unique(index // L)
    out = {k: np.full(len(index), MISSING[v[1]], dtype=v[1]) for k, v in var.items() if v[2] == "point"}
    line_out = {k: np.full(len(lines), MISSING[v[1]], dtype=v[1]) for k, v in var.items() if v[2] == "line"}
    errors: list[str] = []
    if "states" in spec.groups:
        _states(spec, index, out, lines, line_out)
    if "transient" in spec.groups:
        _transient(spec, index, out, errors)
    if "basin" in spec.groups:
        _basin(spec, index, out, errors)
    first = np.isin(lines * L, index)
    return BatchResult(index, out, lines[first], {k: v[first] for k, v in line_out.items()}, errors)


def cost(spec: StudySpec) -> float:
    """Rough seconds per point on one core (to size batches and estimate time)."""
    s = 0.0
    if "states" in spec.groups:
        s += 0.02 / spec.line_length + 2e-4
    if "transient" in spec.groups:
        p = spec.params_at(0)
        s += 1.8e-6 * run_length(p, spec.solver)
    if "basin" in spec.groups:
        s += 3e-3
    return s
