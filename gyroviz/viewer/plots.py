"""The time-series panels: units and fixed y ranges that read at a glance, and one logger per family.

Units and ranges (`choose_scales`)
----------------------------------
Rerun's plots label their y ticks at powers of ten only (1, 10, 100 ... of the logged unit),
and only where the ticks are at least 20 px apart. Angles of a few mrad logged in radians
therefore show a single "0". So every panel is logged in a unit chosen from the run and gets
a fixed y range (a blueprint `ScalarAxis`) in which its ticks carry numbers:

- angles (phi, theta, their envelopes, the rates per unit tau) in mrad, or urad or rad, the
  unit in which the peak reads 1 ... 1000; one range +-R for phi and theta, R the first of
  1, 1.5, 2, 2.5, 3 x 10^k (or 10^(k+1)) above 1.05 x the peak, so that one power of ten spans
  at least 1/6 of the panel and is labelled. phi and theta share it: a 7x smaller theta looks 7x
  smaller.
- energies in units of 10^k I0 omega1^2, the range [0, R] with R between 1 and 5.6 ticks of
  10^(g-1), where g is the number of characters of the widest angle label ("-10": 3). The
  stacked panels then have tick labels of the same width ("100" is as wide as "-10"), the
  same left margin, and one time cursor is one vertical line.
- the error of the analytic solution like the energies, in mrad/urad/nrad or 10^k rad.

Plotted numbers are the run's own values times a power of ten: never exaggerated.

Resolution per panel
--------------------
phi and theta are drawn up to `max_points` samples (min/max buckets above, every extreme
kept); the energies, their parts and the rates change within a drive period only by a ripple,
so they keep the minimum and maximum of buckets a whole number of drive periods long (one
period, or as many as keep a series near `RIPPLE_POINTS`: the band is exact either way);
residuals and the analytic error are per-period maxima from `gyroviz.core.residual`;
envelopes one point per period.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gyroviz.viewer import entities as E
from gyroviz.viewer.chunks import send_rows
from gyroviz.viewer.decimate import minmax_indices, stride
from gyroviz.viewer.motion import time_columns

HEADROOM = 1.05   # the range ends this much above the peak
RIPPLE_POINTS = 40_000  # per energy or rate series: 25 per pixel of a 1600 px wide plot
PAD = 1.03        # and the label at the range's end sits this far inside it, so it is not clipped
MIN_TICKS, MAX_TICKS = 1.0, 5.6  # labelled ticks of a [0, R] panel: a tick of 1/5.6 of ~170 px is 30 px
ENVELOPE_COLOR = (255, 255, 255)  # over the blue and orange bands, and thick: the paper's Fig. 3 line
SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
ANGLE_UNITS = (("rad", 1.0), ("mrad", 1e3), ("µrad", 1e6), ("nrad", 1e9), ("prad", 1e12))


@dataclass(frozen=True)
class Scale:
    """How one panel's values are logged: value x `factor`, in `unit`, shown over `range`.

    Attributes
    ----------
    factor : float
        Logged value = factor x the run's value (a power of ten).
    unit : str
        The unit of the logged values, for the panel title ("mrad", "10⁻⁸ I₀ω₁²").
    range : tuple of float
        (min, max) of the panel's y axis, in logged units.
    """

    factor: float
    unit: str
    range: tuple[float, float]

    def __call__(self, x):
        return np.asarray(x, dtype=float) * self.factor


@dataclass(frozen=True)
class Scales:
    """The units and y ranges of every time-series panel of a run (or of runs shown together).

    Attributes
    ----------
    angle : Scale
        phi, theta and their envelopes: one unit and one range for both.
    rates : Scale
        dphi/dtau, dtheta/dtau, in the angle unit per unit tau.
    energy : Scale
        Mode energies and their kinetic and potential parts.
    residual : tuple of float
        y range of the log10 residual panel.
    error : Scale
        Error of the analytic solution (30)-(31) against the run.
    """

    angle: Scale
    rates: Scale
    energy: Scale
    residual: tuple[float, float] = (-16.0, -8.0)
    error: Scale = field(default_factory=lambda: Scale(1e6, "µrad", (0.0, 1.0)))


def superscript(k: int) -> str:
    """10 to the k as text: 10⁻⁸."""
    return "10" + str(k).translate(SUPERSCRIPT)


def symmetric_range(v: float) -> float:
    """R >= v among 1, 1.5, 2, 2.5, 3, 10 x 10^k: a power of ten spans at least 1/6 of [-R, R]
    (28 px of a 170 px panel, the 1280x720 layout: its label shows)."""
    k = math.floor(math.log10(v))
    return next(m * 10.0 ** k for m in (1, 1.5, 2, 2.5, 3, 10) if m * 10.0 ** k >= v * (1 - 1e-12))


def label_glyphs(r: float) -> int:
    """Characters of the widest tick label of [-r, r]: the minus and the digits of its largest
    labelled power-of-ten multiple ("-10" for r = 15)."""
    step = 10.0 ** math.floor(math.log10(r))
    return 1 + len(str(round(step * math.floor(r / step + 1e-9))))


def angle_scale(peak: float) -> Scale:
    """The angle unit in which `peak` (rad) reads 1 ... 1000, and the range +-R around it."""
    peak = peak if peak > 0 and math.isfinite(peak) else 1e-3
    unit, factor = next(((u, f) for u, f in ANGLE_UNITS if peak * f >= 1.0), ANGLE_UNITS[-1])
    r = symmetric_range(HEADROOM * peak * factor)
    if r >= 1000 and factor > 1:  # e.g. 900 mrad: 1 rad reads better than 1000 mrad
        unit, factor = next((u, f) for u, f in ANGLE_UNITS if f == factor / 1000)
        r = symmetric_range(HEADROOM * peak * factor)
    return Scale(factor, unit, (-PAD * r, PAD * r))


def positive_scale(peak: float, glyphs: int, unit: str, names: dict[int, str] | None = None) -> Scale:
    """A [0, R] panel in units of 10^k `unit` whose widest tick label has `glyphs` digits.

    The ticks are multiples of 10^(glyphs-1); R is between 1 and 5.6 of them and at least
    1.05 x the peak: k is the one power of ten for which that holds. `names` gives the name of a
    unit 10^k (e.g. {-6: "µrad"}); others read "10ᵏ unit".
    """
    peak = peak if peak > 0 and math.isfinite(peak) else 1.0
    tick = 10.0 ** (glyphs - 1)
    v = HEADROOM * peak
    k = math.floor(math.log10(v / (MAX_TICKS / 10 * tick)))
    r = max(v / 10.0 ** k, MIN_TICKS * tick)
    name = (names or {}).get(k) or (unit if k == 0 else f"{superscript(k)} {unit}")
    return Scale(10.0 ** -k, name, (-0.02 * r, PAD * r))


def choose_scales(runs: Sequence, envelopes: Iterable = (), checks: Iterable = ()) -> Scales:
    """The panel units and ranges for `runs` shown together (one run, or all runs of a compare).

    Parameters
    ----------
    runs : sequence of gyroviz.Run
    envelopes : iterable of Envelope or None
        Slow-flow envelopes drawn over the angles (their peaks count too).
    checks : iterable of PeriodCheck or None
        `gyroviz.core.residual.period_check` results: the residual and analytic-error ranges.
    """
    peak = max(max(float(np.max(np.abs(r.phi))), float(np.max(np.abs(r.theta)))) for r in runs)
    for env in envelopes:
        if env is not None and len(env.a1):
            peak = max(peak, float(np.max(env.a1)), float(np.max(env.a2)))
    angle = angle_scale(peak)
    glyphs = label_glyphs(angle.range[1] / PAD)
    rate_peak = max(max(float(np.max(np.abs(r.dphi))), float(np.max(np.abs(r.dtheta)))) for r in runs)
    rate_r = symmetric_range(HEADROOM * rate_peak * angle.factor) if rate_peak > 0 else angle.range[1] / PAD
    rates = Scale(angle.factor, f"{angle.unit} per unit τ", (-PAD * rate_r, PAD * rate_r))
    e_peak = 0.0
    for r in runs:
        e = r.energy
        e_peak = max(e_peak, float(np.max(e.drive)), float(np.max(e.sense)))
    energy = positive_scale(e_peak, glyphs, "I₀ω₁²")
    checks = [c for c in checks if c is not None and len(c)]
    residual: tuple[float, float] = (-16.0, -8.0)
    error = Scale(1e6, "µrad", (0.0, 1.0))
    if checks:
        with np.errstate(divide="ignore"):
            logs = np.concatenate([np.log10(np.concatenate([c.delta1, c.delta2])) for c in checks])
        logs = logs[np.isfinite(logs)]
        if len(logs):
            residual = (math.floor(logs.min()) - 0.5, math.ceil(logs.max()) + 0.5)
        err = max(max(float(np.max(c.error_phi)), float(np.max(c.error_theta))) for c in checks)
        error = positive_scale(err, glyphs, "rad", {0: "rad", -3: "mrad", -6: "µrad", -9: "nrad", -12: "prad"})
    return Scales(angle, rates, energy, residual, error)


@dataclass
class SeriesLog:
    """Where series go: the recording, the entity prefix, the run's time axis and the styles.

    `styles` (series path -> (rgb, legend name)) replaces the default colour and name of a
    series; `points` collects the logged sample count per path.
    """

    rr: Any  # the rerun module, imported by the caller
    rec: Any
    prefix: str
    t: np.ndarray
    styles: dict
    points: dict = field(default_factory=dict)

    def path(self, path: str) -> str:
        return E.join(self.prefix, path)

    def style(self, path: str, color, width: float, name: str | Sequence[str], *, minmax: bool = True,
              count: int = 1, styled: bool = True) -> None:
        """The static SeriesLines of `path` (styled once: a second static style can lose to the
        first); `styled`: `styles` may replace the colour and name."""
        rr = self.rr
        if styled:
            color, name = self.styles.get(path, (color, name))
        c = _rgb(color, alpha=color[3] if len(color) > 3 else None)
        names = [name] * count if isinstance(name, str) else list(name)
        rr.log(self.path(path), rr.SeriesLines(colors=[c] * count, widths=[width] * count, names=names,
                                               aggregation_policy="MinMax" if minmax else None),
               static=True, recording=self.rec)

    def samples(self, path: str, x: np.ndarray, keep: np.ndarray, scale: Scale | None = None) -> None:
        """The run's samples `keep` of `x` (in `scale`'s unit, which is applied to the kept
        samples alone) on every timeline (t, sample, strobe)."""
        self.send(path, keep, self.t[keep], np.asarray(x)[keep], scale)

    def send(self, path: str, idx: np.ndarray, seconds: np.ndarray, y: np.ndarray, scale: Scale | None = None) -> None:
        """Values `y` of the samples `idx` at times `seconds`, on every timeline."""
        rr = self.rr
        y = scale(y) if scale is not None else y
        send_rows(rr, self.path(path), len(idx), lambda sl: (time_columns(rr, seconds[sl], slice(None), idx[sl]),
                                                             rr.Scalars.columns(scalars=y[sl])), self.rec)
        self.points[path] = len(idx)


def series_styles(colors: dict) -> dict[str, tuple]:
    """Colour, line width and the `Scales` field of every per-sample series, by path: the
    angles, their rates, the mode energies and their parts (`colors` of gimbal and plate)."""
    cd, cs = colors["gimbal"], colors["plate"]
    return {f"{E.PHI}/phi": (cd, 1.2, "angle"), f"{E.THETA}/theta": (cs, 1.2, "angle"),
            f"{E.RATES}/dphi": (cd, 1.0, "rates"), f"{E.RATES}/dtheta": (cs, 1.0, "rates"),
            f"{E.ENERGY}/drive": (cd, 2.0, "energy"), f"{E.ENERGY}/sense": (cs, 2.0, "energy"),
            f"{E.ENERGY_PARTS}/kin_drive": (_rgb(cd, 0.6), 1.0, "energy"),
            f"{E.ENERGY_PARTS}/pot_drive": (_rgb(cd, 1.4), 1.0, "energy"),
            f"{E.ENERGY_PARTS}/kin_sense": (_rgb(cs, 0.6), 1.0, "energy"),
            f"{E.ENERGY_PARTS}/pot_sense": (_rgb(cs, 1.4), 1.0, "energy")}


def _rgb(c, scale: float = 1.0, alpha: int | None = None):
    out = tuple(int(min(255, max(0, round(v * scale)))) for v in c[:3])
    return out + ((alpha,) if alpha is not None else ())


def per_period_budget(n: int, samples_per_period: int) -> int:
    """A min/max budget that makes each bucket about one drive period long."""
    return 2 * math.ceil(n / samples_per_period) + 4


def ripple_budget(n: int, samples_per_period: int, cap: int = RIPPLE_POINTS) -> int:
    """A min/max budget of at most about `cap` points whose buckets are a whole number of
    drive periods long (one period when that fits)."""
    periods = math.ceil(n / samples_per_period)
    m = max(1, math.ceil(2 * periods / max(cap, 2)))  # periods per bucket
    return 2 * math.ceil(n / (m * samples_per_period)) + 4


def log_angles(out: SeriesLog, run, scale: Scale, colors: dict, max_points: int) -> None:
    """phi and theta, in the angle unit, up to `max_points` samples (min/max buckets above)."""
    _log_series(out, ((f"{E.PHI}/phi", run.phi), (f"{E.THETA}/theta", run.theta)), scale, colors, max_points)


def log_rates(out: SeriesLog, run, scale: Scale, colors: dict, max_points: int) -> None:
    """dphi/dtau and dtheta/dtau: the min and max of buckets of whole drive periods."""
    budget = min(max_points, ripple_budget(len(run), run.samples_per_period))
    _log_series(out, ((f"{E.RATES}/dphi", run.dphi), (f"{E.RATES}/dtheta", run.dtheta)), scale, colors, budget)


def log_energies(out: SeriesLog, run, scale: Scale, colors: dict, max_points: int) -> None:
    """T1+V1 and T2+V2 (the exchange), and T1, V1, T2, V2 in their tab: min/max of buckets
    of whole drive periods."""
    e = run.energy
    budget = min(max_points, ripple_budget(len(run), run.samples_per_period))
    _log_series(out, [(f"{E.ENERGY}/{name}", getattr(e, name)) for name in ("drive", "sense")]
                + [(f"{E.ENERGY_PARTS}/{name}", getattr(e, name))
                   for name in ("kin_drive", "pot_drive", "kin_sense", "pot_sense")], scale, colors, budget)


def _log_series(out: SeriesLog, series, scale: Scale, colors: dict, budget: int) -> None:
    styles = series_styles(colors)
    for path, x in series:
        color, width, _ = styles[path]
        out.style(path, color, width, E.SERIES[path][0])
        out.samples(path, x, minmax_indices(np.asarray(x), budget), scale)


def log_envelopes(out: SeriesLog, tau: np.ndarray, a1: np.ndarray, a2: np.ndarray, label: str, scale: Scale,
                  params, samples_per_period: int, max_points: int) -> list:
    """+-a1 over phi and +-a2 over theta, one legend entry each; returns the time index used."""
    rr = out.rr
    es = stride(len(tau), max_points)
    tau, a1, a2 = (np.asarray(v)[::es] for v in (tau, a1, a2))
    dtau = params.drive_period / samples_per_period
    seconds, sample = tau / params.omega1, np.round(tau / dtau).astype(np.int64)
    for (path, (name, _)), a in zip(E.ENVELOPES.items(), (a1, a2)):
        color, what = out.styles.get(path, (ENVELOPE_COLOR, label))  # a styled name goes in the brackets
        out.style(path, color, 3.5, f"{name} ({what})", minmax=False, count=2, styled=False)
        y = scale(np.column_stack([a, -a]))

        def columns(sl: slice, y: np.ndarray = y) -> tuple:
            return time_columns(rr, seconds[sl], slice(None), sample[sl]), rr.Scalars.columns(scalars=y[sl])
        send_rows(rr, out.path(path), len(a), columns, out.rec)
        out.points[path] = len(a)
    return time_columns(rr, seconds, slice(None), sample)


def log_residuals(out: SeriesLog, check, colors: dict) -> None:
    """log10 max |Delta1|, |Delta2| per checked drive period (from rest, Delta = 0 in the first
    period, which a log scale cannot show: that point is left out)."""
    for path, d, color in ((f"{E.RESIDUAL}/delta1", check.delta1, colors["gimbal"]),
                           (f"{E.RESIDUAL}/delta2", check.delta2, colors["plate"])):
        with np.errstate(divide="ignore"):
            y = np.log10(d)
        ok = np.isfinite(y)
        out.style(path, color, 1.5, E.SERIES[path][0], minmax=False)
        _send_at(out, path, check.sample[ok], y[ok])


def log_errors(out: SeriesLog, check, scale: Scale, colors: dict) -> None:
    """max |phi_(30) - phi|, |theta_(31) - theta| per checked drive period, in the error unit."""
    for path, e, color in ((f"{E.ERROR}/phi", check.error_phi, colors["gimbal"]),
                           (f"{E.ERROR}/theta", check.error_theta, colors["plate"])):
        out.style(path, color, 1.5, E.ERRORS[path][0], minmax=False)
        _send_at(out, path, check.sample, scale(e))


def _send_at(out: SeriesLog, path: str, sample: np.ndarray, y: np.ndarray) -> None:
    rr = out.rr
    rr.send_columns(out.path(path), indexes=time_columns(rr, out.t, sample), columns=rr.Scalars.columns(scalars=y),
                    recording=out.rec)
    out.points[path] = len(sample)
