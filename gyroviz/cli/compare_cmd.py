"""`gyroviz compare A.mcap B.mcap [C.mcap ...]`: recorded runs overlaid, their differences against
the first, the settings that differ.

The analysis is `gyroviz.core.comparison`, the viewer layout `gyroviz.viewer.compare`.
"""

from __future__ import annotations

import math
from pathlib import Path

VIEWER_FLAGS = ("save", "serve", "connect", "url", "stdout", "headless")


def register(sub) -> None:
    p = sub.add_parser("compare", help="compare two or more recordings: overlay, differences, parameter diff",
                       description="Load two or more gyroviz recordings (A, B, C, ...), compare each with the "
                                   "first and print the settings that differ, the envelope differences "
                                   "(a1, a2 over time on a common grid), the steady-state and settling "
                                   "differences, and a phase-aligned pointwise difference where the runs share "
                                   "the drive frequency; show every run overlaid in Rerun, each in its own "
                                   "colour, with the differences in a tab of their own. With --json only the "
                                   "JSON is printed, and the viewer is used only if a viewer option (--save, "
                                   "--serve, --connect, --headless, --stdout) is given.")
    p.add_argument("files", nargs="+", metavar="FILE.mcap", help="two or more recordings; the first is the reference")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-view", action="store_true", help="print the comparison only; no viewer")
    p.add_argument("--exaggerate", default="auto", metavar="K", help="factor on phi, theta in the 3D views")
    p.add_argument("--out", default="recordings", metavar="DIR", help="folder of the automatic .rrd (default recordings)")
    from gyroviz.viewer.sink import add_viewer_args

    add_viewer_args(p)
    p.set_defaults(func=execute)


def labels_for(n: int) -> list[str]:
    return [chr(ord("A") + i) for i in range(n)]


def _fmt(x) -> str:
    if isinstance(x, float):
        return "nan" if math.isnan(x) else repr(x)
    return str(x)


def _g(x: float, digits: int = 6) -> str:
    return "nan" if math.isnan(x) else f"{x:.{digits}g}"


def report(cmp, recordings, paths) -> list[str]:
    """The text report: one block per run against the first."""
    s = cmp.summary()
    lines = [f"gyroviz compare: {len(recordings)} runs; differences are against the first ({cmp.reference})"]
    for label, r, path, run in zip(cmp.labels, recordings, paths, s["runs"]):
        settle = "; ".join(f"{mode} settles at tau {_g(run[key])}" if not math.isnan(run[key]) else f"{mode} not settled"
                           for mode, key in (("phi", "settle_tau_phi"), ("theta", "settle_tau_theta")))
        lines.append(f"  {label} = {path} ({r.preset or '-'}, {r.state}): end a1 = {_g(run['steady_a1'])}, "
                     f"a2 = {_g(run['steady_a2'])} rad; {settle}; envelope: {run['envelope']}")
    g = s["envelope_grid"]
    lines.append(f"  envelope grid: {g['points']:,} points (one per drive period), "
                 f"tau {_g(g['tau_start'])}..{_g(g['tau_end'])}")
    for d in s["differences"]:
        lines.append(f"  {d['label']} - {d['against']}:")
        if d["params_differ"]:
            w = max(4, *(len(p["name"]) for p in d["params_differ"]))
            lines.append(f"    differing settings ({len(d['params_differ'])}):")
            lines.append(f"      {'name'.ljust(w)}  {d['against'].ljust(22)}  {d['label']}")
            lines += [f"      {p['name'].ljust(w)}  {_fmt(p['reference']).ljust(22)}  {_fmt(p['value'])}"
                      for p in d["params_differ"]]
        else:
            lines.append("    parameters, model and solver settings: identical")
        e, st, se = d["envelope"], d["steady"], d["settling"]
        lines.append(f"    envelope: max Δa1 = {_g(e['max_d_a1'])} rad, max Δa2 = {_g(e['max_d_a2'])} rad "
                     f"(rms {_g(e['rms_d_a1'], 4)}, {_g(e['rms_d_a2'], 4)}; at the end {_g(e['end_d_a1'], 4)}, "
                     f"{_g(e['end_d_a2'], 4)})")
        lines.append(f"    steady amplitude: Δa1 = {_g(st['d_a1'])} rad, Δa2 = {_g(st['d_a2'])} rad")
        unsettled = "  (nan: a run has not settled)" if math.isnan(se["d_tau_phi"] + se["d_tau_theta"]) else ""
        lines.append(f"    settling: Δtau_phi = {_g(se['d_tau_phi'])} ({_g(se['d_s_phi'], 4)} s), "
                     f"Δtau_theta = {_g(se['d_tau_theta'])} ({_g(se['d_s_theta'], 4)} s){unsettled}")
        pw = d["pointwise"]
        if pw is None:
            lines.append(f"    pointwise Δphi left out: {d['pointwise_note']}")
        else:
            lines.append(f"    phase-aligned: max |Δphi| = {_g(pw['max_abs_dphi'])} rad, max |Δtheta| = "
                         f"{_g(pw['max_abs_dtheta'])} rad; over the last {pw['end_periods']} periods "
                         f"{_g(pw['end_max_abs_dphi'], 4)}, {_g(pw['end_max_abs_dtheta'], 4)} "
                         f"(unaligned {_g(pw['end_raw_max_abs_dphi'], 4)}, {_g(pw['end_raw_max_abs_dtheta'], 4)})")
            lines.append(f"      {d['pointwise_note']}")
    if cmp.identical:
        lines.append("  the runs are identical")
    return lines


def execute(args) -> int:
    from gyroviz.cli.common import print_json
    from gyroviz.errors import ParameterError
    from gyroviz.recording import load
    from gyroviz.recording.comparison import compare
    from gyroviz.viewer.compare import RUN_COLORS

    if len(args.files) < 2:
        raise ParameterError(f"{len(args.files)} recording given: compare needs two or more (A.mcap B.mcap ...)")
    if len(args.files) > len(RUN_COLORS):
        raise ParameterError(f"{len(args.files)} recordings are not allowed: at most {len(RUN_COLORS)}, "
                             "one distinct colour each")
    recordings = [load(f) for f in args.files]
    labels = labels_for(len(recordings))
    cmp = compare(*recordings, labels=labels)
    if args.json:
        s = cmp.summary()
        for run_, path, r in zip(s["runs"], args.files, recordings):
            run_.update(path=str(path), state=r.state, preset=r.preset or None)
        print_json(s)
    else:
        for line in report(cmp, recordings, args.files):
            print(line)
    wants_viewer = any(getattr(args, k, None) for k in VIEWER_FLAGS)
    if args.no_view or (args.json and not wants_viewer):
        return 0
    show(args, recordings, labels, cmp, say=print if not args.json else _stderr)
    return 0


def _stderr(msg: str) -> None:
    import sys

    print(msg, file=sys.stderr)


def show(args, recordings, labels, cmp, say=print) -> None:
    """Every run under /runs/<label> in its colour, the comparison under /vs."""
    from gyroviz.viewer import open_sink
    from gyroviz.viewer.compare import compare_blueprint, log_comparison

    stems = [Path(f).name.split(".mcap")[0] for f in args.files]
    name = "compare-" + "-".join(stems)
    if len(name) > 120:
        name = f"compare-{stems[0]}-and-{len(stems) - 1}-more"
    with open_sink(args, name, recordings_dir=args.out, say=say) as sink:
        logged = log_comparison(sink.rec, recordings, cmp, labels=labels,
                                envelopes=[_drawn_envelope(r) for r in recordings], exaggerate=args.exaggerate,
                                paths=[str(f) for f in args.files])
        sink.send_blueprint(compare_blueprint(labels, cmp, logged))
        colors = ", ".join(f"{lab} {c}" for lab, c in zip(labels, logged["colors"]))
        say(f"  viewer: runs under /runs/<label> (colours {colors}), the comparison under /vs; "
            f"3D angles ×{logged['info'][0].exaggerate:g}")


def _drawn_envelope(recording):
    """The slow flow the viewer draws over a run's angles (and checks the run against eqs.
    (30)-(31) with): none for a run under a rate profile, whose analytic solution at a constant
    rate does not apply; its own harmonic fit is drawn instead (the comparison still uses
    its recorded slow flow)."""
    from gyroviz.recording.comparison import slow_flow_of

    return None if getattr(recording, "rate", None) is not None else slow_flow_of(recording)
