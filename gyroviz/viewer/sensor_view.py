"""The sensor view in Rerun: true rate, demodulated rate and its error, quadrature, theta with
its envelope on one time axis, beside the 3D device whose substrate turns by psi(t).

Entity paths (besides the 3D tree of `gyroviz.viewer.entities`)::

    sensor/rate/{true, demodulated}     deg/s (or the unit asked for)
    sensor/error/error                  demodulated - true
    sensor/quadrature/quadrature        quadrature channel, read in the same unit
    sensor/theta/{carrier, envelope, slowflow}   rad: theta, +-|Z2| demodulated, +-a2 of the slow flow
    sensor/profile                      the rate profile and calibration (markdown)
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from gyroviz.viewer import entities as E
from gyroviz.viewer.decimate import minmax_indices
from gyroviz.viewer.plots import HEADROOM, PAD, angle_scale, symmetric_range

SENSOR = "sensor"
# the θ panel's title names its series by colour, only those drawn: a recording may have no slow flow
THETA_SERIES = {"carrier": "θ orange", "envelope": "±|Z₂| white", "slowflow": "±a₂ slow flow violet"}
PANELS = {
    f"{SENSOR}/rate": "rate: true white, demodulated blue",
    f"{SENSOR}/error": "error of the demodulated rate",
    f"{SENSOR}/quadrature": "quadrature channel",
    f"{SENSOR}/theta": " · ".join(THETA_SERIES.values()),
}
MAX_POINTS = 20_000
COLORS = {"true": (230, 230, 230), "demodulated": (66, 165, 245), "error": (239, 83, 80),
          "quadrature": (102, 187, 106), "theta": (245, 166, 35), "envelope": (250, 250, 250),
          "slowflow": (171, 71, 188)}


def describe(profile, omega1: float, unit: str) -> str:
    """The profile in physical units, e.g. "step 0 → 100 deg/s, rise 0.05 s from t = 0.2 s"."""
    to = omega1 / (math.pi / 180 if unit == "deg/s" else 1.0)
    v = profile.values
    if profile.kind == "table":
        return f"table of {len(v['tau'])} points, {min(v['w']) * to:.4g} … {max(v['w']) * to:.4g} {unit}"
    if profile.kind == "constant":
        return f"constant {v['w0'] * to:.4g} {unit}"
    start = f" from t = {v['tau0'] / omega1:.4g} s"
    if profile.kind in ("step", "ramp"):
        span = v["rise"] if profile.kind == "step" else v["duration"]
        word = "rise" if profile.kind == "step" else "over"
        return f"{profile.kind} {v['w0'] * to:.4g} → {v['w1'] * to:.4g} {unit}, {word} {span / omega1:.4g} s{start}"
    def hz(nu: float) -> float:
        return nu * omega1 / (2 * math.pi)

    if profile.kind == "sine":
        return (f"sine {v['w0'] * to:.4g} ± {v['amplitude'] * to:.4g} {unit} at {hz(v['nu']):.4g} Hz{start}")
    return (f"chirp {v['w0'] * to:.4g} ± {v['amplitude'] * to:.4g} {unit}, {hz(v['nu0']):.4g} → "
            f"{hz(v['nu1']):.4g} Hz over {v['duration'] / omega1:.4g} s{start}")


class PanelAxis(NamedTuple):
    """What `log_sensor_view` drew in one plot panel: the unit of its values, the y range whose
    ticks carry numbers (None: the viewer's own) and the title naming the series drawn."""

    unit: str
    range: tuple[float, float] | None
    title: str


def blueprint(unit: str, size: float = 1.4, axes: dict[str, PanelAxis] | None = None):
    """The sensor layout: the device (camera placed for a device of `size` scene units) beside
    the four plots on one time axis and the profile text. `axes` (panel path -> `PanelAxis`,
    from `log_sensor_view`) gives each panel its title and the range at which its ticks carry
    numbers; without it the panels get the full titles and the viewer's ranges."""
    import rerun.blueprint as rrb

    from gyroviz.viewer.blueprint import device_eye
    from gyroviz.viewer.motion import PLAYBACK_SPEED, TIMELINE_STROBE

    axes = axes or {}

    def plot(path: str, title: str):
        panel_unit, r, title = axes.get(path, PanelAxis("rad" if path.endswith("theta") else unit, None, title))
        # no legend box over the data: the titles name the colours (the hover label names every series)
        return rrb.TimeSeriesView(name=f"{title} ({panel_unit})", origin=path,
                                  axis_y=rrb.ScalarAxis(range=r, zoom_lock=False) if r is not None else None,
                                  plot_legend=rrb.PlotLegend(visible=False))

    plots = rrb.Vertical(*(plot(p, t) for p, t in PANELS.items()))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Spatial3DView(origin=E.WORLD, name="device: substrate turned by ψ(t)",
                                         background=(22, 24, 30), eye_controls=device_eye(size),
                                         line_grid=rrb.LineGrid3D(visible=False)),
                       rrb.Vertical(plots, rrb.TextDocumentView(origin=f"{SENSOR}/profile", name="profile"),
                                    row_shares=[6, 1]),
                       column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE_STROBE, playback_speed=PLAYBACK_SPEED, play_state="paused",
                      state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"))


def save_sensor_view(path: str, run, trace, *, unit: str, slow_flow_a2=None, max_points: int = MAX_POINTS) -> None:
    """Write an .rrd of the sensor view of `run` (with its `rate` profile) to `path`.

    `trace` is its demodulated output (`gyroviz.core.sensor.SensorTrace`, calibrated);
    `slow_flow_a2`, the slow flow's sense amplitude at ``trace.tau``, is drawn beside the
    demodulated envelope."""
    import rerun as rr

    rec = rr.RecordingStream("gyroviz-sensor", recording_id=f"sensor-{run.rate.kind}")
    rec.save(path)
    motion, axes = log_sensor_view(rec, run, trace, unit=unit, slow_flow_a2=slow_flow_a2, max_points=max_points)
    rec.send_blueprint(blueprint(unit, motion.size, axes), make_active=True, make_default=True)
    rec.flush(timeout_sec=30.0)
    rec.disconnect()


def show_sensor(sink, recording, *, unit: str = "deg/s", max_points: int = MAX_POINTS, exaggerate="auto",
                exaggerate_turn="auto"):
    """Log a recording made under a rate profile into `sink` with the sensor layout (`gyroviz
    replay`, `gyroviz view`): its recorded demodulated output (demodulated again from the
    samples if it has none) and its recorded slow flow; `exaggerate`, `exaggerate_turn` as
    `log_sensor_view` takes them. Returns the 3D device's `Motion`."""
    from gyroviz.core import sensor
    from gyroviz.core.demod import demodulate

    run = recording.run
    trace = recording.sensor
    if trace is None or not (math.isfinite(trace.scale_factor) and trace.scale_factor != 0):
        cal = sensor.calibrate(run.params)
        dem = demodulate(run.tau, run.phi, run.theta, run.params.p, chi=cal.chi)
        trace = sensor.sensor_trace(dem, cal, run.samples_per_period)
    env = recording.envelope
    a2 = np.interp(trace.tau, env.tau, env.a2) if env is not None and hasattr(env, "phase1") else None
    motion, axes = log_sensor_view(sink.rec, run, trace, unit=unit, slow_flow_a2=a2, max_points=max_points,
                                   exaggerate=exaggerate, exaggerate_turn=exaggerate_turn)
    sink.send_blueprint(blueprint(unit, motion.size, axes))
    return motion


def log_sensor_view(rec, run, trace, *, unit: str, slow_flow_a2=None, max_points: int = MAX_POINTS,
                    exaggerate="auto", exaggerate_turn="auto"):
    """Log the sensor view of `run` into the recording stream `rec` (see `save_sensor_view`);
    returns the `Motion` of its 3D device (`gyroviz.viewer.motion.log_motion`) and the panels'
    axes for `blueprint`: panel path -> `PanelAxis`. Rates read in `unit`, θ in the angle
    unit in which its peak reads 1 ... 1000 (as in the run view). `exaggerate` is the 3D factor
    on phi and theta, `exaggerate_turn` the one on psi ("auto": as `gyroviz run` picks them)."""
    import rerun as rr

    from gyroviz.core.exaggeration import auto_factors
    from gyroviz.core.strobe import strobe
    from gyroviz.viewer.motion import TIMELINE_STROBE, log_motion, parse_factor

    t = run.t
    n = len(run)
    p = run.params
    to = p.omega1 / (math.pi / 180 if unit == "deg/s" else 1.0)

    def send(entity: str, idx, values, names, colors, minmax=False):
        # the carrier needs min/max aggregation: the viewer's default average draws it as 0
        rr.log(entity, rr.SeriesLines(colors=colors, names=names, widths=[1.0 if minmax else 2.0] * len(names),
                                      aggregation_policy="MinMax" if minmax else None), static=True,
               recording=rec)
        # on the strobe timeline too (its times are true times): the plots show whichever is chosen
        rr.send_columns(entity, indexes=[rr.TimeColumn(E.TIMELINE_T, duration=t[idx]),
                                         rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=idx),
                                         rr.TimeColumn(TIMELINE_STROBE, duration=t[idx])],
                        columns=rr.Scalars.columns(scalars=values), recording=rec)

    m = len(trace.tau)
    pick = np.unique(np.linspace(0, m - 1, min(m, max_points // 2)).astype(np.int64))
    slow = np.asarray(trace.index, dtype=np.int64)[pick]
    measured, quad = (c[pick] for c in trace.reading(p.omega1, unit))
    true = run.rate(trace.tau[pick]) * to
    for name, values in (("true", true), ("demodulated", measured)):
        send(f"{SENSOR}/rate/{name}", slow, values, [name], [COLORS[name]])
    send(f"{SENSOR}/error/error", slow, measured - true, ["error"], [COLORS["error"]])
    send(f"{SENSOR}/quadrature/quadrature", slow, quad, ["quadrature"], [COLORS["quadrature"]])
    fast = minmax_indices(run.theta, max_points)
    env = trace.envelope[pick]
    a2 = np.asarray(slow_flow_a2)[pick] if slow_flow_a2 is not None else None
    theta = angle_scale(max(_peak(run.theta[fast]), _peak(env), _peak(a2)))
    send(f"{SENSOR}/theta/carrier", fast, theta(run.theta[fast]), ["θ"], [COLORS["theta"]], minmax=True)
    send(f"{SENSOR}/theta/envelope", slow, theta(np.column_stack([env, -env])), ["±|Z₂|", "±|Z₂|"],
         [COLORS["envelope"]] * 2)
    drawn = ["carrier", "envelope"]
    if a2 is not None:
        send(f"{SENSOR}/theta/slowflow", slow, theta(np.column_stack([a2, -a2])),
             ["±a₂ slow flow", "±a₂ slow flow"], [COLORS["slowflow"]] * 2)
        drawn.append("slowflow")
    axes = {f"{SENSOR}/rate": PanelAxis(unit, _panel_range(true, measured), PANELS[f"{SENSOR}/rate"]),
            f"{SENSOR}/error": PanelAxis(unit, _panel_range(measured - true), PANELS[f"{SENSOR}/error"]),
            f"{SENSOR}/quadrature": PanelAxis(unit, _panel_range(quad), PANELS[f"{SENSOR}/quadrature"]),
            f"{SENSOR}/theta": PanelAxis(theta.unit, theta.range, " · ".join(THETA_SERIES[k] for k in drawn))}

    # 3D: the device as `gyroviz run` draws it, with the substrate's pose replaced by psi(t)
    psi = run.rate.psi(run.tau)
    kt = parse_factor(exaggerate_turn, auto_factors(1.0, float(np.max(np.abs(psi))) or 1.0)[1], "exaggerate_turn")
    still = dataclasses.replace(run, params=run.params.replace(omega_z=0.0), rate=None)
    motion = log_motion(rr, rec, lambda q: q, still, exaggerate=exaggerate, exaggerate_turn=kt, turn="ψ(t)")
    sub = np.unique(np.linspace(0, n - 1, min(n, 4000)).astype(np.int64))

    def yaw(a):
        return np.column_stack([np.zeros_like(a), np.zeros_like(a), np.sin(a / 2), np.cos(a / 2)])

    rr.send_columns(E.SUBSTRATE, indexes=[rr.TimeColumn(E.TIMELINE_T, duration=t[sub]),
                                          rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=sub)],
                    columns=rr.Transform3D.columns(quaternion=yaw(kt * psi[sub])), recording=rec)
    st = strobe(run.tau, run.phi, run.dphi, run.theta, run.dtheta, drive_period=p.drive_period,
                omega1=p.omega1, apparent_hz=motion.apparent_hz)
    rr.send_columns(E.SUBSTRATE, indexes=[rr.TimeColumn(TIMELINE_STROBE, duration=st.tau / p.omega1)],
                    columns=rr.Transform3D.columns(quaternion=yaw(kt * run.rate.psi(st.tau))), recording=rec)
    text = (f"**rate profile** {describe(run.rate, p.omega1, unit)} · model {run.model} · scale factor "
            f"{trace.scale_factor * (math.pi / 180 if unit == 'deg/s' else 1) / p.omega1:.4g} rad of θ "
            f"per {unit} · demodulation phase {trace.chi:.3f} rad · 3D: φ, θ ×{motion.exaggerate:g}, "
            f"ψ(t) ×{kt:g}")
    rr.log(f"{SENSOR}/profile", rr.TextDocument(text, media_type="text/markdown"), static=True, recording=rec)
    return motion, axes


def _peak(*values) -> float:
    """The largest finite |value| of the arrays given (None is skipped; 0 if there is none)."""
    arrays = [np.asarray(v, dtype=float) for v in values if v is not None]
    peaks = [float(np.max(np.abs(v[np.isfinite(v)]), initial=0.0)) for v in arrays if v.size]
    return max(peaks, default=0.0)


def _panel_range(*values) -> tuple[float, float] | None:
    """A y range up to +-R around the values whose power-of-ten ticks are labelled (see
    `gyroviz.viewer.plots.symmetric_range`): one-sided, [0, R], for values of one sign (a step
    up); None (the viewer's own) for all-zero values."""
    peak = _peak(*values)
    if not (peak > 0 and math.isfinite(peak)):
        return None
    finite = [v[np.isfinite(v)] for v in (np.asarray(x, dtype=float) for x in values if x is not None) if v.size]
    lo, hi = min(float(v.min(initial=0.0)) for v in finite), max(float(v.max(initial=0.0)) for v in finite)
    if lo < -1e-3 * peak and hi > 1e-3 * peak:
        r = symmetric_range(HEADROOM * peak)
        return (-PAD * r, PAD * r)
    # one-sided: [0, R] spans half of what [-R, R] does, so R may reach 6 powers of ten
    v = HEADROOM * peak
    k = math.floor(math.log10(v))
    r = next(m * 10.0 ** k for m in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 10) if m * 10.0 ** k >= v * (1 - 1e-12))
    margin = 0.05 * r  # a flat line at 0 stays in view
    return (-margin, PAD * r) if hi >= -lo else (-PAD * r, margin)
