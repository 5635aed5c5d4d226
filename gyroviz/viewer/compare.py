"""Two or more runs in one Rerun recording, every one visible in every panel, and their differences.

Each run is logged by `log_run` under ``/runs/<label>`` in its own hue (`RUN_COLORS`); every
series of a run carries the same legend name, so a panel's legend has one entry per run.
Carrier bands are drawn translucent, and the envelopes that are compared (each run's on the
common grid of `gyroviz.core.comparison`) are logged under ``/vs/envelope/<label>``: Rerun
draws a plot's series in entity-path order, and ``/vs`` comes after ``/runs``, so they are
drawn over every band. The differences against the first run are under ``/vs/diff/<label>``
and in a tab of their own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from gyroviz.errors import ParameterError
from gyroviz.viewer import entities as E
from gyroviz.viewer.motion import PLAYBACK_SPEED, STROBE_LABEL, TIMELINE_STROBE

# Okabe-Ito: distinct hues for colour-blind readers, all readable on the dark background
RUN_COLORS = ((86, 180, 233), (230, 159, 0), (0, 158, 115), (204, 121, 167), (240, 228, 66), (213, 94, 0),
              (150, 150, 255), (200, 200, 200))
BAND_ALPHA = 60  # translucent carrier bands: a band behind another stays visible
ENVELOPE = "vs/envelope"   # +-a in rad, over the bands
AMPLITUDE = "vs/amplitude"  # a alone, in mrad: the envelope plots (half the range, numbers a person reads)
DIFF = "vs/diff"
SUMMARY = "vs/summary"
SENSOR = "vs/sensor"  # runs under a rate profile: true and demodulated rate, error, quadrature (deg/s)
SENSOR_SERIES = ("true", "rate", "error", "quadrature")
RUNS = "runs"
COLOR_NAMES = ("blue", "orange", "green", "pink", "yellow", "red", "lavender", "grey")


def run_color(i: int) -> tuple[int, int, int]:
    """The hue of the i-th run (0 = the reference)."""
    if not 0 <= i < len(RUN_COLORS):
        raise ParameterError(f"run {i + 1} is not allowed: compare shows at most {len(RUN_COLORS)} runs, "
                             "one distinct colour each")
    return RUN_COLORS[i]


def _shade(c, f: float) -> tuple[int, int, int]:
    r, g, b = (int(min(255, max(0, round(v * f)))) for v in c)
    return r, g, b


def run_styles(label: str, color) -> dict:
    """`log_run` styles for one run: every series in the run's hue and named with its label."""
    band = (*color, BAND_ALPHA)
    pale = _shade(color, 0.55)
    styles = {f"{E.PHI}/phi": band, f"{E.THETA}/theta": band, f"{E.RATES}/dphi": band, f"{E.RATES}/dtheta": band,
              f"{E.ENERGY}/drive": color, f"{E.ENERGY}/sense": pale,
              f"{E.ENERGY_PARTS}/kin_drive": color, f"{E.ENERGY_PARTS}/pot_drive": _shade(color, 0.6),
              f"{E.ENERGY_PARTS}/kin_sense": _shade(color, 1.4), f"{E.ENERGY_PARTS}/pot_sense": _shade(color, 0.35),
              f"{E.RESIDUAL}/delta1": color, f"{E.RESIDUAL}/delta2": pale}
    out = {path: (c, label) for path, c in styles.items()}
    # the parts of one run are told apart by name, each run's panel holds only that run
    for path in (f"{E.ENERGY_PARTS}/kin_drive", f"{E.ENERGY_PARTS}/pot_drive", f"{E.ENERGY_PARTS}/kin_sense",
                 f"{E.ENERGY_PARTS}/pot_sense"):
        out[path] = (styles[path], E.SERIES[path][0])
    out.update({path: (color, label) for path in E.ENVELOPES})
    return out


def line_width(i: int, n: int) -> float:
    """Envelope line width of the i-th of n runs: 2 px for the last, 1.5 px more for each earlier one."""
    return 2.0 + 1.5 * (n - 1 - i)


def one_sided(y: tuple[float, float], *arrays: np.ndarray) -> tuple[float, float]:
    """The symmetric range `y` cut to the side the data is on, when it keeps to one (the zero
    line just inside), so a difference of one sign fills its plot."""
    lo = min((float(np.min(a)) for a in arrays if len(a)), default=0.0)
    hi = max((float(np.max(a)) for a in arrays if len(a)), default=0.0)
    if lo >= 0:
        return -0.02 * y[1], y[1]
    if hi <= 0:
        return y[0], -0.02 * y[0]
    return y


def _peak(*arrays: np.ndarray) -> float:
    return max((float(np.max(np.abs(a))) for a in arrays if len(a)), default=0.0)


def legend_names(labels: Sequence[str], runs) -> list[str]:
    """One legend name per run: its label and what sets it apart from the reference."""
    from gyroviz.core.comparison import parameter_diff

    names = []
    for i, (label, r) in enumerate(zip(labels, runs)):
        if i == 0:
            diff = parameter_diff(runs[1], r) if len(runs) > 1 else []
        else:
            diff = parameter_diff(runs[0], r)
        what = ", ".join(f"{n}={v:.3g}" if isinstance(v, float) else f"{n}={v}" for n, _, v in diff[:2])
        names.append(f"{label}: {what}" if what else label)
    return names


def legend_corner(series: Sequence[np.ndarray]) -> str:
    """The top corner the data reaches least: left if the first fifth of the time is quieter
    than the last fifth (a run from rest), else right (a free decay)."""
    early = max((float(np.max(np.abs(x[: max(len(x) // 5, 1)]))) for x in series if len(x)), default=0.0)
    late = max((float(np.max(np.abs(x[-max(len(x) // 5, 1):]))) for x in series if len(x)), default=0.0)
    return "LeftTop" if early <= late else "RightTop"


def log_comparison(recording, recordings: Sequence, cmp, *, labels: Sequence[str], envelopes: Sequence,
                   exaggerate="auto", paths: Sequence[str] = ()) -> dict:
    """Log every run and the comparison `cmp` (`gyroviz.core.comparison.Comparison`).

    Parameters
    ----------
    recording : rerun.RecordingStream
    recordings : sequence of Recording
        The runs, in the order of `cmp.labels` (anything with ``.run``, ``.name``, ``.state``).
    envelopes : sequence of Envelope or None
        Each run's slow flow, drawn by `log_run` (None: its harmonic fit).
    cmp : Comparison
    labels : sequence of str
    exaggerate : float or "auto"
        One factor for every 3D view ("auto": the smallest of the runs' automatic factors).
    paths : sequence of str
        The files, for the summaries.

    Returns
    -------
    dict
        ``{"info": [LogInfo per run], "names": legend names, "colors": colours,
        "corners": legend corner of each run's energy-parts panel, "units": the `Scale` of
        each run's difference plots, "scales": the panels' shared `Scales`}``
    """
    import rerun as rr

    from gyroviz.viewer.decimate import minmax_indices
    from gyroviz.viewer.log import MAX_POINTS
    from gyroviz.viewer.plots import angle_scale
    from gyroviz.viewer.show import Shown, log_runs

    runs = [r.run for r in recordings]
    colors = [run_color(i) for i in range(len(runs))]
    names = legend_names(labels, runs)
    # the runs as `run` and `replay` log theirs, on one unit and range per panel for all (so
    # their bands and lines can be overlaid) and one 3D factor
    shown = [Shown(f"/{RUNS}/{label}", r.run, envelopes[i], run_styles(names[i], colors[i]), f"{label}: {r.name}",
                   [f"{label} = {paths[i]}" if i < len(paths) else label, r.state])
             for i, (label, r) in enumerate(zip(labels, recordings))]
    logged, scales, _ = log_runs(recording, shown, exaggerate=exaggerate)
    infos = list(logged.values())
    w1 = runs[0].params.omega1
    t_env = cmp.envelope_tau / w1
    dtau = runs[0].params.drive_period / runs[0].samples_per_period
    # every timeline of a logged run, the strobe one (the default for Play) included
    env_index = [rr.TimeColumn(E.TIMELINE_T, duration=t_env),
                 rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=np.round(cmp.envelope_tau / dtau).astype(np.int64)),
                 rr.TimeColumn(TIMELINE_STROBE, duration=t_env)]

    def series(path: str, y: np.ndarray, color, name, width: float, index=env_index) -> None:
        cols = 1 if y.ndim == 1 else y.shape[1]
        rr.log(path, rr.SeriesLines(colors=[color] * cols, widths=[width] * cols, names=[name] * cols,
                                    aggregation_policy="MinMax"), static=True, recording=recording)
        rr.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=y), recording=recording)

    for i, (label, env, c, name) in enumerate(zip(labels, cmp.envelopes, colors, names)):
        # the first run drawn first and widest: where runs coincide, each later one lies inside
        # the earlier ones' lines and all stay visible
        w = line_width(i, len(labels))
        series(f"/{ENVELOPE}/{label}/a1", scales.angle(np.column_stack([env.a1, -env.a1])), c, name, w)
        series(f"/{ENVELOPE}/{label}/a2", scales.angle(np.column_stack([env.a2, -env.a2])), c, name, w)
        series(f"/{AMPLITUDE}/{label}/a1", scales.angle(env.a1), c, name, w)
        series(f"/{AMPLITUDE}/{label}/a2", scales.angle(env.a2), c, name, w)
    units = {}
    for d in cmp.differences:
        i = labels.index(d.label)
        c, name = colors[i], f"{names[i]} − {labels[0]}"
        units[d.label] = angle_scale(_peak(d.d_a1, d.d_a2))
        k_unit = units[d.label].factor
        series(f"/{DIFF}/{d.label}/d_a1", d.d_a1 * k_unit, c, name, 2.0)
        series(f"/{DIFF}/{d.label}/d_a2", d.d_a2 * k_unit, _shade(c, 0.55), name, 2.0)
        pw = d.pointwise
        if pw is not None and len(pw.tau):
            units[f"{d.label} pointwise"] = angle_scale(_peak(pw.delta_phi, pw.delta_theta))
            k_unit = units[f"{d.label} pointwise"].factor
            keep = minmax_indices(pw.delta_phi, MAX_POINTS)
            index = [rr.TimeColumn(E.TIMELINE_T, duration=pw.tau[keep] / w1),
                     rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=np.round(pw.tau[keep] / dtau).astype(np.int64)),
                     rr.TimeColumn(TIMELINE_STROBE, duration=pw.tau[keep] / w1)]
            series(f"/{DIFF}/{d.label}/dphi_aligned", pw.delta_phi[keep] * k_unit, c, name, 1.0, index)
            series(f"/{DIFF}/{d.label}/dtheta_aligned", pw.delta_theta[keep] * k_unit, c, name, 1.0, index)
    sensor_labels = _log_sensor(recording, recordings, labels, colors, names, infos)
    rr.log(f"/{SUMMARY}", rr.TextDocument(differences_markdown(cmp, names), media_type=rr.MediaType.MARKDOWN),
           static=True, recording=recording)
    # each run's energy-parts panel: the legend in the top corner its data reaches least
    energy = [r.energy for r in runs]
    corners = {label: legend_corner([e.kin_drive, e.pot_drive, e.kin_sense, e.pot_sense])
               for label, e in zip(labels, energy)}
    return {"info": infos, "names": names, "colors": colors, "corners": corners, "units": units,
            "scales": scales, "sensor": sensor_labels}


def sensor_trace_of(recording):
    """The calibrated demodulated output of a recording under a rate profile: the recorded one,
    else demodulated from its samples; None for a run at a constant rate."""
    if getattr(recording, "rate", None) is None:
        return None
    trace = recording.sensor
    if trace is not None and math.isfinite(trace.scale_factor) and trace.scale_factor != 0:
        return trace
    from gyroviz.core import sensor
    from gyroviz.core.demod import demodulate

    run = recording.run
    cal = sensor.calibrate(run.params)
    dem = demodulate(run.tau, run.phi, run.theta, run.params.p, chi=cal.chi)
    return sensor.sensor_trace(dem, cal, run.samples_per_period)


def _log_sensor(rec, recordings, labels, colors, names, infos) -> list[str]:
    """The sensor channels of the runs made under a rate profile, overlaid under
    /vs/sensor/<label>/{true, rate, error, quadrature} in deg/s, and their substrates turned by
    psi(t) (one factor for all). Returns the labels of those runs."""
    import rerun as rr

    from gyroviz.core.exaggeration import auto_factors
    from gyroviz.core.strobe import advance_for, strobe_instants
    from gyroviz.viewer.log import MAX_POINTS
    from gyroviz.viewer.motion import APPARENT_HZ

    traces = [sensor_trace_of(r) for r in recordings]
    done = [label for label, t in zip(labels, traces) if t is not None]
    if not done:
        return done
    psis = {label: r.run.rate.psi(r.run.tau) for label, r, t in zip(labels, recordings, traces) if t is not None}
    _, kt = auto_factors(1.0, max(float(np.max(np.abs(p))) for p in psis.values()) or 1.0)
    to_dps = 180.0 / math.pi
    for i, (label, r, trace) in enumerate(zip(labels, recordings, traces)):
        if trace is None:
            continue
        run = r.run
        p = run.params
        m = len(trace.tau)
        pick = np.unique(np.linspace(0, m - 1, min(m, MAX_POINTS // 2)).astype(np.int64))
        t = trace.tau[pick] / p.omega1
        idx = np.asarray(trace.index, dtype=np.int64)[pick]
        index = [rr.TimeColumn(E.TIMELINE_T, duration=t), rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=idx),
                 rr.TimeColumn(TIMELINE_STROBE, duration=t)]
        measured, quad = (c[pick] for c in trace.reading(p.omega1, "deg/s"))
        true = run.rate(trace.tau[pick]) * p.omega1 * to_dps
        width = line_width(i, len(labels))
        for name, y, c in (("true", true, _shade(colors[i], 0.55)), ("rate", measured, colors[i]),
                           ("error", measured - true, colors[i]), ("quadrature", quad, colors[i])):
            path = f"/{SENSOR}/{label}/{name}"
            rr.log(path, rr.SeriesLines(colors=[c], widths=[width], names=[f"{names[i]} {name}"]), static=True,
                   recording=rec)
            rr.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=y), recording=rec)
        # the substrate as `gyroviz sensor` turns it: by psi(t), over the pose log_run gave it
        psi = psis[label]
        n = len(run)
        sub = np.unique(np.linspace(0, n - 1, min(n, 4000)).astype(np.int64))
        path = E.join(f"/{RUNS}/{label}", E.SUBSTRATE)

        def yaw(a):
            return np.column_stack([np.zeros_like(a), np.zeros_like(a), np.sin(a / 2), np.cos(a / 2)])

        tsub = run.tau[sub] / p.omega1
        rr.send_columns(path, indexes=[rr.TimeColumn(E.TIMELINE_T, duration=tsub),
                                       rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=sub)],
                        columns=rr.Transform3D.columns(quaternion=yaw(kt * psi[sub])), recording=rec)
        # on the strobe timeline at the very instants log_run posed it (at Omega_z t), so these
        # poses replace those rather than fall between them
        at, _ = strobe_instants(float(run.tau[0]), float(run.tau[-1]), p.drive_period,
                                advance_for(APPARENT_HZ, p.omega1 / p.drive_period))
        rr.send_columns(path, indexes=[rr.TimeColumn(TIMELINE_STROBE, duration=at / p.omega1)],
                        columns=rr.Transform3D.columns(quaternion=yaw(kt * run.rate.psi(at))), recording=rec)
    return done


def _g(x: float, unit: str = "") -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:+.3g}{unit}"


def differences_markdown(cmp, names: Sequence[str]) -> str:
    """The differences against the first run, as short markdown lines."""
    s = cmp.summary()
    lines = [f"## Differences against {cmp.reference}", ""]
    for i, (run, name) in enumerate(zip(s["runs"], names)):
        lines.append(f"- **{name}** ({COLOR_NAMES[i]}): steady a₁ {run['steady_a1']:.4g}, a₂ {run['steady_a2']:.4g} rad "
                     f"({run['envelope']})")
    for d in s["differences"]:
        e, st, se = d["envelope"], d["steady"], d["settling"]
        lines += ["", f"### {d['label']} − {d['against']}",
                  "settings: " + (", ".join(f"{p['name']} {p['reference']!r} → {p['value']!r}"
                                            for p in d["params_differ"]) or "identical"),
                  "",
                  f"- envelope: max Δa₁ {_g(e['max_d_a1'])}, max Δa₂ {_g(e['max_d_a2'])} rad",
                  f"- steady: Δa₁ {_g(st['d_a1'])}, Δa₂ {_g(st['d_a2'])} rad",
                  f"- settling: Δτ φ {_g(se['d_tau_phi'])}, θ {_g(se['d_tau_theta'])}"]
        pw = d["pointwise"]
        if pw is None:
            lines.append(f"- pointwise Δφ left out: {d['pointwise_note']}")
        else:
            lines.append(f"- phase-aligned: max |Δφ| {pw['max_abs_dphi']:.3g}, |Δθ| {pw['max_abs_dtheta']:.3g} rad "
                         f"(unaligned {pw['raw_max_abs_dphi']:.3g}); {d['pointwise_note']}")
    return "\n".join(lines)


def compare_blueprint(labels: Sequence[str], cmp, logged: dict):
    """The layout of a comparison: a tab of the runs overlaid, one of the differences against the
    first run, one of each run's energy parts.

    Parameters
    ----------
    labels : sequence of str
    cmp : Comparison
    logged : dict
        What `log_comparison` returned.
    """
    import rerun.blueprint as rrb

    info = logged["info"][0]
    size = info.size
    # each 3D view has a column's full height (one per tab, or side by side); the camera steps
    # back in narrow views so the axis names stay in view; the in-scene text (the factor and
    # timeline notes, the same for every run) is left to the view titles and each run's summary
    from gyroviz.viewer.blueprint import device_eye

    narrow, wide = device_eye(size, 1.15), device_eye(size, 0.9)

    def view3d(lab: str, name: str, eye=narrow, where: str = ""):
        world = E.join(f"{RUNS}/{lab}", E.WORLD)
        return rrb.Spatial3DView(origin=world, name=f"{name} · device 3D ×{info.exaggerate:g}{where}",
                                 contents=[f"+ {world}/**", f"- {E.join(f'{RUNS}/{lab}', E.LABEL)}",
                                           f"- {E.join(f'{RUNS}/{lab}', STROBE_LABEL)}"],
                                 background=(22, 24, 30), eye_controls=eye, line_grid=rrb.LineGrid3D(visible=False))

    def views3d_of(labs, eye=narrow, where: str = ""):
        # `where` tells a view of the same device in another tab apart (`snapshot --view` picks by name)
        return [view3d(lab, name, eye, where) for lab, name in zip(labels, logged["names"]) if lab in labs]

    def column3d(labs, where: str = ""):
        # one 3D view per tab at the column's full height: stacked, each would be a strip
        views = views3d_of(labs, where=where)
        return views[0] if len(views) == 1 else rrb.Tabs(*views)

    scales = logged["scales"]

    def plot(name: str, contents: list[str], corner: Any = "LeftTop", legend: bool = True, y=None):
        # a fixed range whose tick labels show (`gyroviz.viewer.plots`), or Rerun's own
        return rrb.TimeSeriesView(name=name, origin="/", contents=contents,
                                  plot_legend=rrb.PlotLegend(corner=corner, visible=legend),
                                  axis_y=rrb.ScalarAxis(range=y, zoom_lock=False) if y is not None else None)

    def each(path: str, labs: Sequence[str] = labels, root: str = RUNS) -> list[str]:
        return [f"/{root}/{lab}/{path}" for lab in labs]

    # three stacked plots leave no room for a legend off the data: the colours are in the titles
    key = ", ".join(f"{lab} {COLOR_NAMES[i]}" for i, lab in enumerate(labels))
    ua, ue = scales.angle.unit, scales.energy.unit
    phi = plot(f"φ ({ua}) · {key} · envelopes ±a₁ on top", each("a1", root=ENVELOPE) + each(f"{E.PHI}/phi"),
               legend=False, y=scales.angle.range)
    theta = plot(f"θ ({ua}) · {key} · envelopes ±a₂ on top", each("a2", root=ENVELOPE) + each(f"{E.THETA}/theta"),
                 legend=False, y=scales.angle.range)
    energy = plot(f"energy ({ue}) · drive bright, sense dark · colours as above", each(f"{E.ENERGY}/**"),
                  legend=False, y=scales.energy.range)
    # every run's envelope as a line first: bands of runs with similar amplitudes cover each other
    # phi and theta on one scale, as in a run's layout: a 7x larger sense motion is seen as such
    amplitude = (-0.02 * scales.angle.range[1], scales.angle.range[1])
    env_a1 = plot(f"a₁ ({ua}), drive amplitude · {key}", each("a1", root=AMPLITUDE), legend=False, y=amplitude)
    env_a2 = plot(f"a₂ ({ua}), sense amplitude · {key}", each("a2", root=AMPLITUDE), legend=False, y=amplitude)
    overlay = rrb.Tabs(rrb.Vertical(env_a1, env_a2, energy, name="envelopes"),
                       rrb.Vertical(phi, theta, name="bands"))
    texts = [rrb.TextDocumentView(name=f"summary {lab}", origin=f"/{RUNS}/{lab}/{E.SUMMARY}") for lab in labels]
    side = rrb.Tabs(rrb.TextDocumentView(name="differences", origin=f"/{SUMMARY}"), *texts)
    runs_tab = rrb.Horizontal(column3d(labels), overlay, side, column_shares=[4, 5, 3], name="runs")
    # every device at once, side by side in a row
    devices_tab = rrb.Horizontal(*views3d_of(labels, wide if len(labels) <= 2 else narrow, " · side by side"),
                                 name="devices side by side")

    ref = labels[0]
    # one column per run against the reference: each plot scales to its own difference (a small
    # change next to a large one would be a flat line on a shared axis), one series, no legend
    columns = []
    for d in cmp.differences:
        i = labels.index(d.label)
        who = f"{d.label} − {ref} ({COLOR_NAMES[i]})"
        u = logged["units"][d.label]
        # both envelope differences in one plot (one unit, bright and dark): taller plots, with numbers
        views = [plot(f"{who}: Δa₁ bright, Δa₂ dark ({u.unit}), envelopes",
                      [f"/{DIFF}/{d.label}/d_a1", f"/{DIFF}/{d.label}/d_a2"], legend=False,
                      y=one_sided(u.range, d.d_a1, d.d_a2))]
        if f"{d.label} pointwise" in logged["units"]:
            u = logged["units"][f"{d.label} pointwise"]
            views += [plot(f"{who}: Δφ phase-aligned ({u.unit})", [f"/{DIFF}/{d.label}/dphi_aligned"],
                           legend=False, y=u.range),
                      plot(f"{who}: Δθ phase-aligned ({u.unit})", [f"/{DIFF}/{d.label}/dtheta_aligned"],
                           legend=False, y=u.range)]
        columns.append(rrb.Vertical(*views, name=f"{d.label} − {ref}"))
    text = rrb.TextDocumentView(name=f"figures against {ref}", origin=f"/{SUMMARY}")
    if len(columns) <= 3:
        diff_tab = rrb.Horizontal(*columns, text, column_shares=[3] * len(columns) + [2],
                                  name=f"differences against {ref}")
    else:
        diff_tab = rrb.Horizontal(rrb.Tabs(*columns), text, column_shares=[3, 1], name=f"differences against {ref}")
    parts = [plot(f"{name}: kinetic T, potential V ({ue})", [f"/{RUNS}/{lab}/{E.ENERGY_PARTS}/**"],
                  logged["corners"][lab], y=scales.energy.range)
             for lab, name in zip(labels, logged["names"])]
    parts_tab = rrb.Vertical(*parts, name="energy parts")
    tabs = [runs_tab, diff_tab, parts_tab, devices_tab]
    sensed = logged.get("sensor") or []
    if sensed:
        skey = ", ".join(f"{lab} {COLOR_NAMES[labels.index(lab)]}" for lab in sensed)

        def sensor_paths(name: str) -> list[str]:
            return [f"/{SENSOR}/{lab}/{name}" for lab in sensed]

        sensor_plots = rrb.Vertical(
            plot(f"rate (deg/s): true dark, demodulated bright · {skey}", sensor_paths("true") + sensor_paths("rate"),
                 legend=False),
            plot(f"error of the demodulated rate (deg/s) · {skey}", sensor_paths("error"), legend=False),
            plot(f"quadrature channel (deg/s) · {skey}", sensor_paths("quadrature"), legend=False))
        tabs.insert(1, rrb.Horizontal(column3d(sensed, " · sensor"), sensor_plots, column_shares=[2, 3], name="sensor"))
    return rrb.Blueprint(
        rrb.Tabs(*tabs),
        rrb.TimePanel(timeline=TIMELINE_STROBE, playback_speed=PLAYBACK_SPEED, play_state="paused", state="collapsed"),
        rrb.SelectionPanel(state="collapsed"), rrb.BlueprintPanel(state="collapsed"), collapse_panels=False)
