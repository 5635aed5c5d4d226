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

import numpy as np

from gyroviz.viewer import entities as E
from gyroviz.viewer.decimate import minmax_indices

SENSOR = "sensor"
PANELS = {
    f"{SENSOR}/rate": "rate: true and demodulated",
    f"{SENSOR}/error": "error of the demodulated rate",
    f"{SENSOR}/quadrature": "quadrature channel",
    f"{SENSOR}/theta": "θ and its envelope (rad)",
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


def blueprint(unit: str):
    import rerun.blueprint as rrb

    def plot(path: str, title: str):
        return rrb.TimeSeriesView(name=title, origin=path,
                                  plot_legend=rrb.PlotLegend(corner="LeftTop", visible=True))

    plots = rrb.Vertical(*(plot(p, t if p.endswith("theta") else f"{t} ({unit})") for p, t in PANELS.items()))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Spatial3DView(origin=E.WORLD, name="device: substrate turned by ψ(t)"),
                       rrb.Vertical(plots, rrb.TextDocumentView(origin=f"{SENSOR}/profile", name="profile"),
                                    row_shares=[6, 1]),
                       column_shares=[3, 2]),
        rrb.TimePanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"))


def save_sensor_view(path: str, run, dem, true, measured, quad, *, unit: str, calibration,
                     slow_flow_a2=None, max_points: int = MAX_POINTS) -> None:
    """Write an .rrd of the sensor view of `run` (with its `rate` profile) to `path`; with
    `slow_flow_a2` (per sample of the run), the slow flow's envelope beside the demodulated one."""
    import rerun as rr

    from gyroviz.core.exaggeration import auto_factors
    from gyroviz.core.strobe import strobe
    from gyroviz.viewer.motion import TIMELINE_STROBE, log_motion

    rec = rr.RecordingStream("gyroviz-sensor", recording_id=f"sensor-{run.rate.kind}")
    rec.save(path, default_blueprint=blueprint(unit))
    t = run.t
    n = len(run)

    def send(entity: str, idx, values, names, colors, minmax=False):
        # the carrier needs min/max aggregation: the viewer's default average draws it as 0
        rr.log(entity, rr.SeriesLines(colors=colors, names=names, widths=[1.0 if minmax else 2.0] * len(names),
                                      aggregation_policy="MinMax" if minmax else None), static=True,
               recording=rec)
        rr.send_columns(entity, indexes=[rr.TimeColumn(E.TIMELINE_T, duration=t[idx]),
                                         rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=idx)],
                        columns=rr.Scalars.columns(scalars=values), recording=rec)

    slow = np.unique(np.linspace(0, n - 1, min(n, max_points // 2)).astype(np.int64))
    for name, values in (("true", true), ("demodulated", measured)):
        send(f"{SENSOR}/rate/{name}", slow, values[slow], [name], [COLORS[name]])
    send(f"{SENSOR}/error/error", slow, (measured - true)[slow], ["error"], [COLORS["error"]])
    send(f"{SENSOR}/quadrature/quadrature", slow, quad[slow], ["quadrature"], [COLORS["quadrature"]])
    fast = minmax_indices(run.theta, max_points)
    send(f"{SENSOR}/theta/carrier", fast, run.theta[fast], ["θ"], [COLORS["theta"]], minmax=True)
    env = np.abs(dem.Z2)
    send(f"{SENSOR}/theta/envelope", slow, np.column_stack([env[slow], -env[slow]]), ["±|Z₂|", "±|Z₂|"],
         [COLORS["envelope"]] * 2)
    if slow_flow_a2 is not None:
        send(f"{SENSOR}/theta/slowflow", slow, np.column_stack([slow_flow_a2[slow], -slow_flow_a2[slow]]),
             ["±a₂ slow flow", "±a₂ slow flow"], [COLORS["slowflow"]] * 2)

    # 3D: the device as `gyroviz run` draws it, with the substrate's pose replaced by psi(t)
    psi = run.rate.psi(run.tau)
    _, kt = auto_factors(1.0, float(np.max(np.abs(psi))) or 1.0)
    still = dataclasses.replace(run, params=run.params.replace(omega_z=0.0))
    motion = log_motion(rr, rec, lambda p: p, still, exaggerate_turn=kt)
    sub = np.unique(np.linspace(0, n - 1, min(n, 4000)).astype(np.int64))

    def yaw(a):
        return np.column_stack([np.zeros_like(a), np.zeros_like(a), np.sin(a / 2), np.cos(a / 2)])

    rr.send_columns(E.SUBSTRATE, indexes=[rr.TimeColumn(E.TIMELINE_T, duration=t[sub]),
                                          rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=sub)],
                    columns=rr.Transform3D.columns(quaternion=yaw(kt * psi[sub])), recording=rec)
    p = run.params
    st = strobe(run.tau, run.phi, run.dphi, run.theta, run.dtheta, drive_period=p.drive_period,
                omega1=p.omega1, apparent_hz=motion.apparent_hz)
    rr.send_columns(E.SUBSTRATE, indexes=[rr.TimeColumn(TIMELINE_STROBE, duration=st.tau / p.omega1)],
                    columns=rr.Transform3D.columns(quaternion=yaw(kt * run.rate.psi(st.tau))), recording=rec)
    text = (f"**rate profile** {describe(run.rate, p.omega1, unit)} · model {run.model} · scale factor "
            f"{calibration.scale_factor * (math.pi / 180 if unit == 'deg/s' else 1) / p.omega1:.4g} rad of θ "
            f"per {unit} · demodulation phase {calibration.chi:.3f} rad · 3D: φ, θ ×{motion.exaggerate:g}, "
            f"ψ(t) ×{kt:g}")
    rr.log(f"{SENSOR}/profile", rr.TextDocument(text, media_type="text/markdown"), static=True, recording=rec)
    rec.flush(timeout_sec=30.0)
    rec.disconnect()
