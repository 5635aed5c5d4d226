"""`gyroviz study`: maps over one to three parameters, on Dask, written to Zarr as they go."""

from __future__ import annotations

import re
import sys
from pathlib import Path

from gyroviz.cli.common import print_json
from gyroviz.config import read_toml, resolve_params
from gyroviz.errors import ParameterError

# the maps that answer the paper's questions out of the box: preset, axes, quantities, --set
MAPS = {
    "uniqueness": ("paper-small-damping", ["sigma=-3e-4:3e-4:241", "c=1e-5:6e-5:51"], ["states"], []),
    "settling": ("paper-small-damping", ["sigma=-3e-4:3e-4:21", "c=1.5e-5:6e-5:10"], ["transient"], []),
    "basins": ("paper-small-damping", ["phi0=-0.03:0.03:101", "dphi0=-0.03:0.03:101"], ["basin"],
               ["sigma=-1.2e-4"]),
}


def register(sub) -> None:
    p = sub.add_parser(
        "study", help="maps over 1-3 parameters: steady states, transients, basins (Dask, Zarr)",
        description="A grid over one to three parameters (any of Params, or c for c1 = c2 together), each "
                    "axis linear or logarithmic, on any preset. Quantities: 'states' (slow-flow steady "
                    "states: how many, how many stable, amplitudes, folds, Hopf points), 'transient' (the "
                    "full model from the point's initial state: end amplitudes, settling time, overshoot, "
                    "class settled/settling/modulated), 'basin' (the stable state the slow flow ends on). "
                    "Runs on a local Dask cluster (or --scheduler), writes an xarray Zarr store as it goes "
                    "and resumes a killed study given the same --out. Needs pip install 'gyroviz[study]'.")
    p.add_argument("--map", choices=tuple(MAPS), help="a ready study: uniqueness (sigma x c, states), settling "
                   "(sigma x c, transient), basins (the drive's phase plane phi0 x dphi0 at sigma=-1.2e-4, basin)")
    p.add_argument("--file", metavar="FILE", help="TOML study file (preset, axes, quantities, [params], [solver])")
    p.add_argument("--axis", action="append", default=[], metavar="NAME=START:STOP:N[:log]",
                   help="a grid axis, e.g. sigma=-3e-4:3e-4:61 or c=1e-5:5e-5:21:log (repeat for 2 or 3 axes)")
    p.add_argument("--quantities", metavar="LIST", help="comma-separated: states, transient, basin (default: states)")
    g = p.add_argument_group("parameters (applied in this order)")
    g.add_argument("--preset", default=None, metavar="NAME", help="named parameter set (default: paper)")
    g.add_argument("--config", metavar="FILE", help="TOML file of KEY = VALUE parameters")
    g.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter (repeatable)")
    s = p.add_argument_group("solver (transient quantities)")
    s.add_argument("--model", choices=("cubic", "exact"), default=None, help="equations of motion (default: cubic)")
    s.add_argument("--tau-end", type=float, default=None, metavar="T",
                   help="run length (default: 16/min(c1, c2) per point, within [2e5, 4e6])")
    s.add_argument("--samples-per-period", type=int, default=None, metavar="N", help="default: 8")
    s.add_argument("--rtol", type=float, default=None, help="default: 1e-10")
    s.add_argument("--atol", type=float, default=None, help="default: 1e-14")
    s.add_argument("--run-on", type=int, default=None, metavar="K",
                   help="continue a still-settling run up to K times (default: 3)")
    x = p.add_argument_group("execution and output")
    x.add_argument("--out", metavar="PATH", help="Zarr store (default: studies/NAME.zarr); the same --out resumes")
    x.add_argument("--scheduler", metavar="ADDRESS", help="run on this dask scheduler (tcp://host:port)")
    x.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local cluster size (default: the cores; 0: a plain loop without Dask)")
    x.add_argument("--processes", action="store_true", help="local cluster of processes instead of threads")
    x.add_argument("--points-per-task", type=int, default=None, metavar="N", help="batch size (default: ~2 s of work)")
    x.add_argument("--figures", action="store_true", help="also write the maps as PNG beside the store")
    x.add_argument("--rerun", metavar="FILE.rrd", help="also write the maps to a Rerun recording (gyroviz view FILE.rrd)")
    x.add_argument("--json", action="store_true", help="print a JSON summary")
    x.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def spec_from_args(args):
    from gyroviz.core.study import Solver, StudySpec, make_axis, parse_axis

    preset, axes, quantities, sets = "paper", [], ["states"], []
    params_table: dict = {}
    solver: dict = {}
    if args.map:
        preset, axes, quantities, sets = MAPS[args.map]
        axes, sets = list(axes), list(sets)
    if args.file:
        data = read_toml(args.file, "study file")
        known = {"preset", "axes", "quantities", "params", "solver"}
        bad = sorted(set(data) - known)
        if bad:
            raise ParameterError(f"unknown key {bad[0]!r} in study file {args.file!r}; allowed: {', '.join(sorted(known))}")
        preset = data.get("preset", preset)
        axes = list(data.get("axes", axes))
        quantities = list(data.get("quantities", quantities))
        params_table = dict(data.get("params", {}))
        solver = dict(data.get("solver", {}))
    if args.preset:
        preset = args.preset
    if args.axis:
        axes = list(args.axis)
    if args.quantities:
        quantities = [q.strip() for q in args.quantities.split(",") if q.strip()]
    if not axes:
        raise ParameterError("a study needs one to three axes: --axis NAME=START:STOP:N[:log], a --file, or a --map")
    parsed = []
    for a in axes:
        if isinstance(a, dict):
            try:
                parsed.append(make_axis(a["name"], float(a["start"]), float(a["stop"]), a["points"], a.get("scale", "linear")))
            except KeyError as exc:
                raise ParameterError(f"axis {a!r} lacks {exc.args[0]!r}; an axis table has name, start, stop, points"
                                     " and optionally scale") from None
        else:
            parsed.append(parse_axis(str(a)))
    sets = sets + [f"{k}={v}" for k, v in params_table.items()] + list(args.sets)
    base = resolve_params(preset, args.config, sets)
    for key, value in (("model", args.model), ("tau_end", args.tau_end), ("samples_per_period", args.samples_per_period),
                       ("rtol", args.rtol), ("atol", args.atol), ("run_on", args.run_on)):
        if value is not None:
            solver[key] = value
    fields = set(Solver.__dataclass_fields__)
    bad = sorted(set(solver) - fields)
    if bad:
        raise ParameterError(f"unknown solver setting {bad[0]!r}; allowed: {', '.join(sorted(fields))}")
    sp = solver.get("samples_per_period", 8)
    if isinstance(sp, bool) or not isinstance(sp, int) or sp < 4:
        raise ParameterError(f"samples_per_period={sp!r} is not allowed: an integer >= 4")
    return StudySpec(base, tuple(parsed), tuple(quantities), Solver(**solver), preset)


def default_out(args, spec) -> Path:
    name = args.map or "study-" + "-".join(a.name for a in spec.axes)
    return Path("studies") / f"{re.sub(r'[^A-Za-z0-9_.-]', '_', name)}.zarr"


def run(args) -> int:
    from gyroviz.study.runner import run_study

    spec = spec_from_args(args)
    if args.workers is not None and args.workers < 0:
        raise ParameterError(f"--workers {args.workers} is not allowed: 0 (a plain loop) or more")
    if args.points_per_task is not None and args.points_per_task < 1:
        raise ParameterError(f"--points-per-task {args.points_per_task} is not allowed: 1 or more")
    out = Path(args.out) if args.out else default_out(args, spec)
    if args.rerun and not Path(args.rerun).parent.exists():
        raise ParameterError(f"--rerun {args.rerun!r} is not allowed: its directory does not exist")
    if not out.parent.exists():
        if args.out:
            raise ParameterError(f"--out {str(out)!r} is not allowed: the directory {str(out.parent)!r} does not exist")
        out.parent.mkdir(parents=True)
    if not args.quiet and not args.json:
        print(f"gyroviz study: {spec.npoints} points ({' x '.join(a.text() for a in spec.axes)}), "
              f"{', '.join(spec.groups)}, preset {spec.preset} -> {out}", file=sys.stderr)
    res = run_study(spec, out, scheduler=args.scheduler, workers=args.workers, processes=args.processes or None,
                    points_per_task=args.points_per_task, progress=not args.quiet)
    summary = summarize(out)
    figures = []
    if args.figures:
        from gyroviz.study.maps import plot_study

        figures = [str(f) for f in plot_study(out)]
    if args.rerun:
        from gyroviz.study.rerun_view import save_rerun

        figures.append(str(save_rerun(out, args.rerun, [Path(f) for f in figures])))
    if args.json:
        print_json({"out": str(out), "points": res.total, "computed": res.computed, "done": res.done,
                    "elapsed_s": res.elapsed_s, "threads": res.workers, "dashboard": res.dashboard,
                    "errors": res.errors, "figures": figures, **summary})
        return 0
    print(f"gyroviz study: {res.computed} points computed, {res.done}/{res.total} done in {res.elapsed_s:.3g} s "
          f"on {res.workers} thread(s) -> {out}")
    for k, v in summary.items():
        print(f"  {k}: {v}")
    for e in res.errors[:10]:
        print(f"  failed: {e}")
    for f in figures:
        print(f"  wrote {f}")
    return 0


def summarize(path) -> dict:
    """Headline numbers of a study's results: classes, critical damping, basins."""
    import numpy as np

    from gyroviz.core.study import CLASSES
    from gyroviz.study.maps import critical_damping
    from gyroviz.study.store import open_results

    ds = open_results(path).load()
    out: dict = {}
    if "class" in ds:
        c = ds["class"].values.ravel()
        out["classes"] = {name: int((c == i).sum()) for i, name in enumerate(CLASSES)}
    if "n_stable" in ds:
        out["max_stable_states"] = int(ds["n_stable"].max())
        cc = critical_damping(ds)
        if cc is not None:
            out["critical_damping"] = cc
    if "basin" in ds:
        b = ds["basin"].values.ravel()
        out["basins"] = {str(int(k)): int((b == k).sum()) for k in np.unique(b)}
    return out
