"""`gyroviz figures`: the paper's Figs. 3-5 recomputed, as PNG and SVG."""

from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser("figures", help="write the paper's Figs. 3-5 (PNG and SVG; needs matplotlib)",
                       description="Fig. 3: time histories with the envelope; Fig. 4: residuals of the "
                                   "analytic solution and its error against the numerical one; Fig. 5: "
                                   "amplitude vs detuning for c = 2.2e-5 and 4.0e-5 with stability, folds "
                                   "and sweeps. Needs the optional extra: pip install 'gyroviz[figures]'.")
    p.add_argument("--out", default="figures", metavar="DIR", help="output directory (default: figures)")
    p.add_argument("--only", type=int, action="append", choices=(3, 4, 5), metavar="N",
                   help="only figure N (repeatable)")
    p.add_argument("--sweep-model", default="cubic", choices=("slowflow", "cubic", "exact"),
                   help="model of the Fig. 5 sweep points (default: cubic, the independent check of the "
                        "slow-flow curves, about 2 minutes; slowflow: seconds)")
    p.add_argument("--sweep-points", type=int, default=25, metavar="N", help="sweep points per direction")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the Fig. 5 sweeps on this dask scheduler (tcp://host:port)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local Dask cluster size for the Fig. 5 sweeps (default: the cores; 0: one after the "
                        "other, here)")
    p.add_argument("--format", dest="formats", action="append", choices=("png", "svg"),
                   help="output format (repeatable; default: png and svg)")
    p.set_defaults(func=execute)


def execute(args) -> int:
    from gyroviz.figures import make_figures

    paths = make_figures(args.out, formats=tuple(args.formats or ("png", "svg")),
                         which=tuple(args.only or (3, 4, 5)), sweep_model=args.sweep_model,
                         sweep_points=args.sweep_points, scheduler=args.scheduler, workers=args.workers,
                         progress=lambda msg: print(f"  {msg} ...", file=sys.stderr))
    for path in paths:
        print(path)
    return 0
