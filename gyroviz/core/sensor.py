"""Sensor characteristics from the slow flow: calibration, scale factor, step response, bandwidth.

The sensor's output is the rate channel of `gyroviz.core.demod`: the sense envelope referred
to the drive's phase and turned by the demodulation phase chi, y = Re(S e^{i chi}), in rad of
theta. In the slow flow's states x = [Re A1, Im A1, Re A2, Im A2] (Z_k = 2 A_k) that is
y = Re(2 A2 conj(A1)/|A1| e^{i chi}). Every characteristic here is computed from the
modulation equations for any j's, w, sigma and damping; `gyroviz.core.demod` gives the same
channels from a full-model run, which is how the tests check them.

With the drive open loop (f0 fixed) the Coriolis coupling also takes energy out of the drive:
in the linear slow flow with sigma = 0, w = 1 the steady sense amplitude is
a2 = f0 |j3| omega_z / (c1 c2 - j2 j3 omega_z^2), so the scale factor is linear only for
omega_z^2 << c1 c2 / (-j2 j3), and the output peaks at omega_z = sqrt(c1 c2 / (-j2 j3)) and falls
beyond it (docs/sensor.md).
`agc=True` holds the drive amplitude a1 at its value at rest by adjusting f0 (an ideal
amplitude control loop), which removes that bend; the sense nonlinearity alpha2 remains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyroviz.core import modulation as mod
from gyroviz.core.equations import barriers
from gyroviz.core.params import Params
from gyroviz.core.rate import RateProfile
from gyroviz.core.slowflow import integrate_states
from gyroviz.errors import ParameterError, SimulationError


def _settle_time(params: Params) -> float:
    c = min(c for c in (params.c1, params.c2, 1.0) if c > 0) if (params.c1 > 0 or params.c2 > 0) else 0.0
    if c <= 0:
        raise ParameterError("c1=0 and c2=0 are not allowed here: an undamped sensor has no steady output")
    return 30.0 / c


def _q(params: Params, wz: float, f0: float | None = None) -> np.ndarray:
    return mod.coefficients(params.replace(omega_z=float(wz), f0=params.f0 if f0 is None else float(f0)))


def _polish(x: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Newton steps on the steady slow flow from a settled state."""
    for _ in range(8):
        f = mod.field_real(x, q)
        J = mod.jacobian(x, q)
        try:
            dx = np.linalg.solve(J, f)
        except np.linalg.LinAlgError:
            break
        x = x - dx
        if np.abs(dx).max() <= 1e-15 * max(1e-300, np.abs(x).max()):
            break
    return x


def output(x: np.ndarray, chi: float = 0.0) -> np.ndarray:
    """The complex sense output S e^{i chi} of slow-flow states x (..., 4)."""
    x = np.asarray(x, dtype=float)
    A1 = x[..., 0] + 1j * x[..., 1]
    A2 = x[..., 2] + 1j * x[..., 3]
    mag = np.abs(A1)
    return 2.0 * A2 * np.conj(A1) / np.where(mag > 0, mag, 1.0) * np.exp(1j * chi)


@dataclass(frozen=True)
class SteadyPoint:
    """A steady slow-flow state at one rate: state x, drive f0 used, amplitudes, stability."""

    omega_z: float
    x: np.ndarray
    f0: float
    a1: float
    a2: float
    stable: bool
    escaped: bool


def _agc_newton(params: Params, wz: float, x: np.ndarray, f0: float, a1: float):
    """Newton on the steady slow flow with f0 unknown and |A1| = a1/2: (x, f0) or None."""
    r2 = (0.5 * a1) ** 2
    z = np.concatenate([x, [f0]])
    for _ in range(40):
        q = _q(params, wz, z[4])
        f = mod.field_real(z[:4], q)
        J = mod.jacobian(z[:4], q)
        M = np.zeros((5, 5))
        M[:4, :4] = J
        M[:4, 4] = -0.25 * np.array([1.0, 0.0, 0.0, 0.0])  # d(A1')/d f0 = -1/4
        M[4, :2] = 2.0 * z[:2]
        F = np.concatenate([f, [z[0] ** 2 + z[1] ** 2 - r2]])
        try:
            dz = np.linalg.solve(M, F)
        except np.linalg.LinAlgError:
            return None
        z = z - dz
        if np.abs(dz[:4]).max() <= 1e-13 * np.abs(z[:4]).max() and abs(dz[4]) <= 1e-13 * abs(z[4]):
            return z[:4], float(z[4])
    return None


def steady_point(params: Params, wz: float, x0: np.ndarray, *, agc_a1: float | None = None,
                 f0: float | None = None) -> SteadyPoint:
    """The slow flow settled at rate `wz` from x0. With `agc_a1`, the ideal amplitude control:
    f0 is whatever holds a1 = agc_a1, found by Newton's method from (x0, f0) (continuation
    in small steps of the rate)."""
    T = _settle_time(params)
    f0 = params.f0 if f0 is None else f0
    phi_b, theta_b = barriers(params)
    x = np.asarray(x0, dtype=float)
    if agc_a1 is not None:
        found = _agc_newton(params, wz, x, f0, agc_a1)
        if found is None:
            return SteadyPoint(wz, x, f0, math.nan, math.nan, False, True)
        x, f0 = found
        q = _q(params, wz, f0)
    else:
        q = _q(params, wz, f0)
        try:
            xs, _ = integrate_states(q, x, np.array([T]))
        except SimulationError:
            return SteadyPoint(wz, x, f0, math.nan, math.nan, False, True)
        x = _polish(xs[-1], q)
    a1, a2 = 2 * math.hypot(x[0], x[1]), 2 * math.hypot(x[2], x[3])
    if not (math.isfinite(a1) and math.isfinite(a2)) or a1 > phi_b or a2 > theta_b:
        return SteadyPoint(wz, x, f0, a1, a2, False, True)
    ev = np.linalg.eigvals(mod.jacobian(x, q))
    return SteadyPoint(wz, x, f0, a1, a2, bool(np.all(ev.real < 0)), False)


def rest_state(params: Params) -> np.ndarray:
    """The slow-flow state the driven sensor settles to at omega_z = 0, from rest."""
    return steady_point(params, 0.0, np.zeros(4)).x


@dataclass(frozen=True)
class Calibration:
    """Demodulation phase chi and scale factor at zero rate.

    scale_factor is d y / d omega_z at omega_z = 0 in rad of theta per unit omega_z; per_dps
    the same per °/s (with params.omega1).
    """

    chi: float
    scale_factor: float
    per_dps: float
    x0: np.ndarray


def calibrate(params: Params, *, agc: bool = False) -> Calibration:
    """The small-rate response from the linearised slow flow at omega_z = 0: dx/d omega_z =
    -J^{-1} df/d omega_z (f is affine in omega_z at a fixed state); chi makes it positive real."""
    x0 = rest_state(params)
    q0, q1 = _q(params, 0.0), _q(params, 1.0)
    dfdw = mod.field_real(x0, q1) - mod.field_real(x0, q0)
    J = mod.jacobian(x0, q0)
    if agc:  # a1 held: add f0 as an unknown with the constraint d|A1| = 0
        dfdf0 = mod.field_real(x0, mod.coefficients(params.replace(omega_z=0.0, f0=params.f0 + 1.0))) \
            - mod.field_real(x0, q0)
        A1 = x0[:2]
        M = np.zeros((5, 5))
        M[:4, :4] = J
        M[:4, 4] = dfdf0
        M[4, :2] = A1 / np.linalg.norm(A1)
        rhs = np.concatenate([-dfdw, [0.0]])
        dx = np.linalg.solve(M, rhs)[:4]
    else:
        dx = np.linalg.solve(J, -dfdw)
    h = 1e-7
    dS = (output(x0 + h * dx) - output(x0 - h * dx)) / (2 * h)
    if abs(dS) == 0:
        raise ParameterError("this sensor has no rate response at omega_z = 0 (f0 = 0 or j3 = 0?)")
    chi = -float(np.angle(dS))
    sf = float(abs(dS))
    return Calibration(chi, sf, sf * (math.pi / 180.0) / params.omega1, x0)


@dataclass(frozen=True, eq=False)
class ScaleFactor:
    """Steady output over a range of rates, swept outward from 0 and back.

    Attributes
    ----------
    omega_z : ndarray
        Rates (ascending).
    output, output_back : ndarray
        Rate channel y (rad of theta) swept outward from 0 and back toward 0 (nan if escaped).
    quadrature : ndarray
    a1 : ndarray
        Drive amplitude on the outward sweep.
    f0 : ndarray
        Drive torque used (constant without agc).
    escaped, multivalued : ndarray of bool
    calibration : Calibration
    full_scale : (float, float)
        The rates around 0 between which the output is single-valued, increasing and no
        escape occurs.
    nonlinearity : float
        Largest deviation from the straight line of slope `calibration.scale_factor` within
        the full-scale range, relative to the largest output there.
    agc : bool
    """

    omega_z: np.ndarray
    output: np.ndarray
    output_back: np.ndarray
    quadrature: np.ndarray
    a1: np.ndarray
    f0: np.ndarray
    escaped: np.ndarray
    multivalued: np.ndarray
    calibration: Calibration
    full_scale: tuple[float, float]
    nonlinearity: float
    agc: bool


def scale_factor(params: Params, rate_max: float, *, n: int = 41, agc: bool = False,
                 rate_min: float | None = None) -> ScaleFactor:
    """Steady rate-channel output for omega_z from `rate_min` (default -rate_max) to `rate_max`.

    Each side is swept quasi-statically outward from 0 (each rate settling from the state the
    previous one left) and back, so a multi-valued response shows as two different outputs.
    """
    if not (isinstance(rate_max, (int, float)) and math.isfinite(rate_max) and rate_max > 0):
        raise ParameterError(f"rate_max={rate_max!r} is not allowed: a finite rate > 0")
    lo = -rate_max if rate_min is None else float(rate_min)
    if not (math.isfinite(lo) and lo < rate_max):
        raise ParameterError(f"rate_min={rate_min!r} is not allowed: a finite rate below rate_max")
    if not (isinstance(n, int) and 5 <= n <= 2001):
        raise ParameterError(f"n={n!r} is not allowed: 5 to 2001 rates")
    cal = calibrate(params, agc=agc)
    grid = np.unique(np.concatenate([np.linspace(lo, rate_max, n), [0.0]]))
    i0 = int(np.flatnonzero(grid == 0.0)[0])
    m = grid.size
    y = np.full(m, np.nan)
    yb = np.full(m, np.nan)
    quad = np.full(m, np.nan)
    a1 = np.full(m, np.nan)
    f0s = np.full(m, params.f0)
    esc = np.zeros(m, dtype=bool)
    a1_ref = 2 * math.hypot(*cal.x0[:2]) if agc else None
    for side in (range(i0, m), range(i0, -1, -1)):
        idx = list(side)
        x, f0 = cal.x0, params.f0
        reached: list[int] = []
        for i in idx:
            pt = steady_point(params, grid[i], x, agc_a1=a1_ref, f0=f0)
            if pt.escaped:
                esc[idx[len(reached):]] = True
                break
            x, f0 = pt.x, pt.f0
            s = output(pt.x, cal.chi)
            y[i], quad[i], a1[i], f0s[i] = s.real, s.imag, pt.a1, pt.f0
            reached.append(i)
        for i in reversed(reached):  # and back toward 0
            pt = steady_point(params, grid[i], x, agc_a1=a1_ref, f0=f0)
            x, f0 = pt.x, pt.f0
            yb[i] = output(pt.x, cal.chi).real
    scale = max(np.nanmax(np.abs(y)) if np.any(np.isfinite(y)) else 0.0, 1e-300)
    multi = np.abs(y - yb) > 1e-6 * scale
    bad = esc | multi | ~np.isfinite(y)
    # full scale: outward from 0 while nothing is bad and the output keeps increasing
    hi = i0
    while hi + 1 < m and not bad[hi + 1] and y[hi + 1] > y[hi]:
        hi += 1
    lo_i = i0
    while lo_i - 1 >= 0 and not bad[lo_i - 1] and y[lo_i - 1] < y[lo_i]:
        lo_i -= 1
    inside = slice(lo_i, hi + 1)
    yin = y[inside]
    line = cal.scale_factor * grid[inside]
    nl = float(np.max(np.abs(yin - line)) / max(np.max(np.abs(yin)), 1e-300)) if yin.size > 1 else math.nan
    return ScaleFactor(grid, y, yb, quad, a1, f0s, esc, multi, cal, (float(grid[lo_i]), float(grid[hi])), nl, agc)


# ---- step response --------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class StepResponse:
    """The rate-channel output after a smooth step of the rate from 0 to `rate`.

    Times are measured from the start of the step. `ringing` is the angular frequency of the
    oscillation about the final value (nan if none), `beat` the imaginary part of the
    least-damped oscillatory eigenvalue of the linearised slow flow at the final state: for
    matched linear modes omega_z/2, the envelopes' ringing, whose energy exchange between drive
    and sense beats at twice it, the normal-mode split omega_z. When the swing is larger than
    the drive can give (omega_z well above c), the drive amplitude passes near zero, the
    reference phase turns and the output rings with harmonics.
    """

    tau: np.ndarray
    output: np.ndarray
    final: float
    rise_time: float
    overshoot: float
    settling_time: float
    ringing: float
    beat: float
    profile: RateProfile
    calibration: Calibration
    f0: np.ndarray | None = None  # the drive torque over time, with an amplitude loop


def agc_flow(params: Params, profile: RateProfile, x0: np.ndarray, tau: np.ndarray, agc_time: float,
             a1_ref: float | None = None):
    """The slow flow with an integrating amplitude loop on f0 (time constant `agc_time`):
    f0' = f0 (a1_ref - a1) / (a1_ref agc_time), from the state `x0` and ``params.f0``; a1_ref
    (default the drive amplitude of `x0`) is the amplitude held. Returns the states (n, 4)
    and f0 (n,) at the times `tau`."""
    from scipy.integrate import solve_ivp

    q1 = mod.coefficients(params.replace(omega_z=1.0))
    a1_ref = 2 * math.hypot(x0[0], x0[1]) if a1_ref is None else float(a1_ref)
    j2, j3, j4 = q1[mod.K2], q1[mod.K3], params.j4

    def f(t, z):
        wz, dwz = profile.evaluate(np.array([t]))
        q = q1.copy()
        q[mod.K2], q[mod.K3], q[mod.F0] = j2 * wz[0], j3 * wz[0], z[4]
        d = mod.field_real(z[:4], q)
        e1, e2 = 0.25 * j4 * dwz[0], 0.5 * dwz[0]  # the Euler torque, as in the slow flow
        d = d + np.array([-e1 * z[3], e1 * z[2], -e2 * z[1], e2 * z[0]])
        a1 = 2 * math.hypot(z[0], z[1])
        return np.concatenate([d, [z[4] * (a1_ref - a1) / (a1_ref * agc_time)]])

    sol = solve_ivp(f, (tau[0], tau[-1]), np.concatenate([x0, [params.f0]]), t_eval=tau, rtol=1e-9,
                    atol=1e-14, method="RK45")
    if not sol.success:
        raise SimulationError(f"the slow flow with the amplitude loop failed: {sol.message}")
    return sol.y[:4].T, sol.y[4]


def _crossing(tau, y, level):
    above = np.flatnonzero(y >= level)
    if above.size == 0:
        return math.nan
    k = int(above[0])
    if k == 0:
        return float(tau[0])
    return float(tau[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (tau[k] - tau[k - 1]))


def step_response(params: Params, rate: float, *, rise: float | None = None, duration: float | None = None,
                  settle_band: float = 0.02, samples: int = 20001, agc_time: float | None = None) -> StepResponse:
    """Step response of the slow flow from the settled state at rest to the rate `rate`.

    `rise` (tau, default a tenth of the sense time 2/c2) is the step's rise time; `duration`
    (default 12 sense times) the length after the step's start. With `agc_time` (tau), an
    integrating amplitude loop on f0 of that time constant holds the drive amplitude.
    """
    if agc_time is not None and not (math.isfinite(agc_time) and agc_time > 0):
        raise ParameterError(f"agc_time={agc_time!r} is not allowed: a time constant > 0 (tau)")
    cal = calibrate(params, agc=agc_time is not None)
    c = params.c2 if params.c2 > 0 else params.c1
    rise = 0.2 / c if rise is None else float(rise)
    duration = 24.0 / c if duration is None else float(duration)
    profile = RateProfile.step(0.0, rate, rise=rise, tau0=0.0)
    tau = np.linspace(0.0, duration, samples)
    f0_t = None
    if agc_time is None:
        q = mod.coefficients(params.replace(omega_z=1.0))
        x, _ = integrate_states(q, cal.x0, tau, 1e-10, 1e-14, rate=profile.packed, j4=params.j4)
        final_pt = steady_point(params, rate, x[-1])
    else:
        x, f0_t = agc_flow(params, profile, cal.x0, tau, float(agc_time))
        final_pt = steady_point(params, rate, x[-1], agc_a1=2 * math.hypot(*cal.x0[:2]), f0=float(f0_t[-1]))
    y = output(x, cal.chi).real
    yf = float(output(final_pt.x, cal.chi).real)
    sign = 1.0 if yf >= 0 else -1.0
    ys = sign * y
    yfs = sign * yf
    t10, t90 = _crossing(tau, ys, 0.1 * yfs), _crossing(tau, ys, 0.9 * yfs)
    overshoot = max(0.0, float((ys.max() - yfs) / yfs)) if yfs else math.nan
    outside = np.flatnonzero(np.abs(ys - yfs) > settle_band * abs(yfs))
    settling = float(tau[outside[-1] + 1]) if outside.size and outside[-1] + 1 < tau.size else (
        math.nan if outside.size else 0.0)
    # ringing: from the crossings of the final value after the rise, two per period (not
    # evenly spaced when the swing is larger than the final value)
    after = tau > (t90 if math.isfinite(t90) else rise)
    d = ys[after] - yfs
    cross = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1]))
    ringing = math.nan
    if cross.size >= 3:
        tt = tau[after][cross]
        ringing = float(2 * math.pi / np.mean(tt[2:] - tt[:-2]))
    ev = np.linalg.eigvals(mod.jacobian(final_pt.x, _q(params, rate, final_pt.f0)))
    osc = ev[np.abs(ev.imag) > 1e-12 * max(1e-300, np.abs(ev).max())]
    beat = float(abs(osc[np.argmax(osc.real)].imag)) if osc.size else math.nan
    return StepResponse(tau, y, yf, t90 - t10, overshoot, settling, ringing, beat, profile, cal, f0_t)


# ---- bandwidth ----------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Bandwidth:
    """Small-signal response of the rate channel to a sinusoidal rate, from the linearised
    slow flow: gain (relative to DC) and phase (degrees) at the angular frequencies `nu`
    (per tau), the -3 dB point `nu_3db` and the mechanical estimate `nu_mechanical`."""

    nu: np.ndarray
    gain: np.ndarray
    phase_deg: np.ndarray
    nu_3db: float
    nu_mechanical: float
    calibration: Calibration

    def frequency_hz(self, omega1: float) -> np.ndarray:
        return self.nu * omega1 / (2 * math.pi)


def transfer(params: Params, nu, *, bias: float = 0.0, cal: Calibration | None = None) -> np.ndarray:
    """H(nu) / H(0) of the rate channel for a small rate modulation about `bias`."""
    cal = cal or calibrate(params)
    x0 = cal.x0 if bias == 0.0 else steady_point(params, bias, cal.x0).x
    q0, q1 = _q(params, bias), _q(params, bias + 1.0)
    B = mod.field_real(x0, q1) - mod.field_real(x0, q0)
    J = mod.jacobian(x0, q0)
    h = 1e-7 * max(np.abs(x0).max(), 1e-300)
    C = np.array([(output(x0 + h * e, cal.chi).real - output(x0 - h * e, cal.chi).real) / (2 * h)
                  for e in np.eye(4)])
    nu = np.atleast_1d(np.asarray(nu, dtype=float))
    H = np.array([C @ np.linalg.solve(1j * v * np.eye(4) - J, B) for v in nu])
    H0 = C @ np.linalg.solve(-J, B)
    return H / H0


def mechanical_bandwidth(params: Params) -> float:
    """The textbook estimate: the sense resonator's half line width c2/2 when the modes are
    matched within it, else about 0.54 times the mode split |w^2 - 1|/2 (per tau)."""
    split = abs(params.w * params.w - 1.0) / 2.0
    return max(params.c2 / 2.0, 0.54 * split)


def bandwidth(params: Params, *, nu=None, bias: float = 0.0) -> Bandwidth:
    """Gain and phase over `nu` (default a log grid around the mechanical estimate) and the
    -3 dB point, found by bisection on the gain."""
    cal = calibrate(params)
    est = mechanical_bandwidth(params)
    nu = np.geomspace(est / 100, est * 100, 201) if nu is None else np.asarray(nu, dtype=float)
    H = transfer(params, nu, bias=bias, cal=cal)
    gain = np.abs(H)
    nu3 = math.nan
    below = np.flatnonzero(gain < 1 / math.sqrt(2))
    if below.size and below[0] > 0:
        a, b = nu[below[0] - 1], nu[below[0]]
        for _ in range(60):
            mid = math.sqrt(a * b)
            if abs(transfer(params, [mid], bias=bias, cal=cal)[0]) < 1 / math.sqrt(2):
                b = mid
            else:
                a = mid
        nu3 = math.sqrt(a * b)
    return Bandwidth(nu, gain, np.degrees(np.unwrap(np.angle(H))), nu3, est, cal)


def check_rate(params: Params, profile: RateProfile, *, steps: int = 24) -> None:
    """Refuse a profile whose extreme rates have no steady motion below the barriers: the
    slow flow is followed from rest out to each extreme in `steps` steps."""
    x0 = rest_state(params)
    for end in profile.extent:
        if end == 0.0:
            continue
        x = x0
        for wz in np.linspace(0.0, end, steps + 1)[1:]:
            pt = steady_point(params, float(wz), x)
            if pt.escaped:
                raise ParameterError(
                    f"rate omega_z={end:.6g} ({end * params.omega1 * 180 / math.pi:.4g} deg/s) is past the escape: "
                    f"from omega_z={wz:.4g} ({wz * params.omega1 * 180 / math.pi:.4g} deg/s) the steady motion "
                    "goes over the softening barrier; allowed are rates below it")
            x = pt.x


MAX_TRACE = 20_000  # about this many points of a recorded sensor output (low-passed: a few a period suffice)


@dataclass(frozen=True, eq=False)
class SensorTrace:
    """The demodulated output of a run, at every `stride`-th sample: what a recording keeps.

    Attributes
    ----------
    index : ndarray of int
        The samples of the run the values belong to.
    tau : ndarray
    rate, quadrature, envelope : ndarray
        The rate and quadrature channels and the sense envelope |Z2|, in rad of theta.
    chi : float
        The demodulation phase.
    scale_factor : float
        Rad of theta per unit omega_z (nan: not calibrated).
    cutoff : float
        The demodulator's low-pass cutoff (angular frequency per tau).
    stride : int
    """

    index: np.ndarray
    tau: np.ndarray
    rate: np.ndarray
    quadrature: np.ndarray
    envelope: np.ndarray
    chi: float
    scale_factor: float
    cutoff: float
    stride: int

    def reading(self, omega1: float, unit: str = "deg/s") -> tuple[np.ndarray, np.ndarray]:
        """The rate and quadrature channels read as a rate in `unit` ("deg/s" or "rad/s")."""
        if not (math.isfinite(self.scale_factor) and self.scale_factor != 0):
            raise ParameterError("this sensor output has no scale factor: it cannot be read as a rate")
        to = omega1 / ((math.pi / 180.0) if unit == "deg/s" else 1.0) / self.scale_factor
        return self.rate * to, self.quadrature * to


def trace_stride(n: int, samples_per_period: int, max_points: int = MAX_TRACE) -> int:
    """Every how many samples a run of `n` samples keeps its sensor output: at most about
    `max_points` points, but at least one a drive period (which wins for a run longer than
    `max_points` drive periods)."""
    return max(1, min(int(samples_per_period), -(-n // max_points)))


def sensor_trace(dem, calibration: Calibration | None, samples_per_period: int,
                 max_points: int = MAX_TRACE) -> SensorTrace:
    """The `SensorTrace` of a demodulated run (`gyroviz.core.demod.demodulate`), with the
    scale factor of `calibration` (None: uncalibrated)."""
    n = len(dem.tau)
    stride = trace_stride(n, samples_per_period, max_points)
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)  # the run's end, so the trace spans the run
    sf = math.nan if calibration is None else float(calibration.scale_factor)
    return SensorTrace(idx, dem.tau[idx], dem.rate[idx], dem.quadrature[idx], np.abs(dem.Z2[idx]), float(dem.chi),
                       sf, float(dem.cutoff), stride)
