"""`gyroviz compare A.mcap B.mcap`: two recorded runs overlaid, their differences, what differs.

Both runs go into one Rerun recording under /runs/A and /runs/B (blue and red), through
the same `log_run` as a live run; the differences B - A under /runs/diff. The grid rule is
in `gyroviz.recording.comparison`.
"""

from __future__ import annotations

import math
from pathlib import Path

COLORS = {"A": (70, 140, 255), "B": (255, 90, 70)}
VIEWER_FLAGS = ("save", "serve", "connect", "url", "stdout", "headless")


def register(sub) -> None:
    p = sub.add_parser("compare", help="compare two recordings: overlay, differences, parameter diff",
                       description="Load two gyroviz recordings, compare them on a common grid and print the "
                                   "parameters that differ and the summary figures (max |dphi|, |dtheta|, "
                                   "steady amplitude and settling-time differences); show both runs "
                                   "overlaid in Rerun under /runs/A and /runs/B with the difference series. "
                                   "With --json only the JSON is printed, and the viewer is used only if a "
                                   "viewer option (--save, --serve, --connect, --headless, --stdout) is given.")
    p.add_argument("a", metavar="A.mcap")
    p.add_argument("b", metavar="B.mcap")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-view", action="store_true", help="print the comparison only; no viewer")
    p.add_argument("--exaggerate", default="auto", metavar="K", help="factor on phi, theta in the 3D views")
    p.add_argument("--out", default="recordings", metavar="DIR", help="folder of the automatic .rrd (default recordings)")
    from gyroviz.viewer.sink import add_viewer_args

    add_viewer_args(p)
    p.set_defaults(func=execute)


def _fmt(x) -> str:
    if isinstance(x, float):
        return "nan" if math.isnan(x) else repr(x)
    return str(x)


def report(cmp, a, b, pa: str, pb: str) -> list[str]:
    s = cmp.summary()
    lines = [f"gyroviz compare: A = {pa} ({a.preset or '-'}, {a.state}), B = {pb} ({b.preset or '-'}, {b.state})"]
    if cmp.param_diff:
        w = max(len(n) for n, _, _ in cmp.param_diff)
        lines.append(f"  differing settings ({len(cmp.param_diff)}):")
        lines.append(f"    {'name'.ljust(w)}  {'A'.ljust(22)}  B")
        lines += [f"    {n.ljust(w)}  {_fmt(va).ljust(22)}  {_fmt(vb)}" for n, va, vb in cmp.param_diff]
    else:
        lines.append("  parameters, model and solver settings: identical")
    g = s["grid"]
    how = "same grid, no interpolation" if not g["interpolated"] else f"run {g['interpolated']} interpolated (cubic Hermite)"
    lines.append(f"  common grid: {g['samples']:,} samples, tau {g['tau_start']:.6g}..{g['tau_end']:.6g} ({how})")
    lines.append(f"  max |Δphi|   = {s['max_abs_dphi']:.6g} rad")
    lines.append(f"  max |Δtheta| = {s['max_abs_dtheta']:.6g} rad")
    lines.append(f"  steady amplitude: Δa1 = {s['d_a1']:.6g} rad (A {s['a']['a1']:.6g}, B {s['b']['a1']:.6g}), "
                 f"Δa2 = {s['d_a2']:.6g} rad (A {s['a']['a2']:.6g}, B {s['b']['a2']:.6g})")
    lines.append(f"  settling: Δtau_phi = {s['d_settle_tau_phi']:.6g} ({s['d_settle_s_phi']:.4g} s), "
                 f"Δtau_theta = {s['d_settle_tau_theta']:.6g} ({s['d_settle_s_theta']:.4g} s)"
                 + ("  (nan: a run has not settled)" if math.isnan(s['d_settle_tau_phi'] + s['d_settle_tau_theta']) else ""))
    if cmp.identical:
        lines.append("  the runs are identical")
    return lines


def execute(args) -> int:
    from gyroviz.cli.common import print_json
    from gyroviz.recording import compare, load

    a, b = load(args.a), load(args.b)
    cmp = compare(a, b)
    if args.json:
        print_json({"a": str(args.a), "b": str(args.b), "a_state": a.state, "b_state": b.state, **cmp.summary(),
                    "identical": cmp.identical})
    else:
        for line in report(cmp, a, b, args.a, args.b):
            print(line)
    wants_viewer = any(getattr(args, k, None) for k in VIEWER_FLAGS)
    if args.no_view or (args.json and not wants_viewer):
        return 0
    show(args, a, b, cmp, say=print if not args.json else _stderr)
    return 0


def _stderr(msg: str) -> None:
    import sys

    print(msg, file=sys.stderr)


def show(args, a, b, cmp, say=print) -> None:
    """Both runs under /runs/A and /runs/B in their colours, the differences under /runs/diff."""
    import numpy as np
    import rerun as rr
    import rerun.blueprint as rrb

    from gyroviz.cli.replay_cmd import slow_envelope
    from gyroviz.viewer import build_blueprint, log_run, open_sink
    from gyroviz.viewer import entities as E
    from gyroviz.viewer.decimate import minmax_indices
    from gyroviz.viewer.log import MAX_POINTS, auto_exaggeration

    # one factor for both, so the 3D views compare like with like
    k = args.exaggerate if args.exaggerate != "auto" else min(auto_exaggeration(a.run)[0], auto_exaggeration(b.run)[0])
    name = f"compare-{Path(args.a).name.split('.mcap')[0]}-{Path(args.b).name.split('.mcap')[0]}"
    with open_sink(args, name, recordings_dir=args.out, say=say) as sink:
        rec = sink.rec
        infos = {}
        for label, r in (("A", a), ("B", b)):
            c = COLORS[label]
            light = tuple(min(255, int(v * 0.6 + 100)) for v in c)
            dark, pale = tuple(int(v * 0.6) for v in c), tuple(min(255, int(v * 0.3 + 170)) for v in c)
            shades = {f"{E.PHI}/phi": c, f"{E.THETA}/theta": c, f"{E.RATES}/dphi": c, f"{E.RATES}/dtheta": light,
                      f"{E.ENERGY}/drive": c, f"{E.ENERGY}/sense": light, f"{E.ENERGY_PARTS}/kin_drive": c,
                      f"{E.ENERGY_PARTS}/pot_drive": dark, f"{E.ENERGY_PARTS}/kin_sense": light,
                      f"{E.ENERGY_PARTS}/pot_sense": pale}
            styles = {path: (color, f"{E.SERIES[path][0]} {label}") for path, color in shades.items()}
            env = slow_envelope(r)
            styles.update({path: (pale, f"{'slow flow' if env is not None else 'harmonic fit'} {label}")
                           for path in E.ENVELOPES})
            infos[label] = log_run(r.run, env, exaggerate=k, recording=rec, prefix=f"/runs/{label}",
                                   name=f"{label}: {r.name}", notes=[f"{label} = {r.path}", r.state], styles=styles)
        t = cmp.tau / a.params.omega1
        sample = np.round((cmp.tau - cmp.tau[0]) / (cmp.tau[1] - cmp.tau[0])).astype(np.int64)
        for key, x, label in (("dphi", cmp.delta_phi, "Δφ = φB − φA"), ("dtheta", cmp.delta_theta, "Δθ = θB − θA")):
            path = f"/runs/diff/{key}"
            rr.log(path, rr.SeriesLines(colors=(230, 230, 230), names=label, aggregation_policy="MinMax"),
                   static=True, recording=rec)
            keep = minmax_indices(x, MAX_POINTS)
            rr.send_columns(path, indexes=[rr.TimeColumn(E.TIMELINE_T, duration=t[keep]),
                                           rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=sample[keep])],
                            columns=rr.Scalars.columns(scalars=x[keep]), recording=rec)
        p = a.params
        base = build_blueprint(prefixes=("/runs/A", "/runs/B"), exaggerate=infos["A"].exaggerate,
                               response_plot=False, residuals=False, size=infos["A"].size,
                               drive_period_s=p.drive_period / p.omega1)
        diff = rrb.Vertical(rrb.TimeSeriesView(name="Δφ = φB − φA (rad)", origin="/runs/diff/dphi"),
                            rrb.TimeSeriesView(name="Δθ = θB − θA (rad)", origin="/runs/diff/dtheta"),
                            name="differences B − A")
        sink.send_blueprint(rrb.Blueprint(rrb.Tabs(base.root_container, diff), base.time_panel,
                                          rrb.SelectionPanel(state="collapsed"), rrb.BlueprintPanel(state="collapsed")))
        say(f"  viewer: A under /runs/A (blue), B under /runs/B (red), differences under /runs/diff; "
            f"3D angles ×{infos['A'].exaggerate:g}")
