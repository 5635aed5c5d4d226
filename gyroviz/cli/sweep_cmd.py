"""`gyroviz sweep`: quasi-static frequency sweeps with the slow flow or the full equations."""

from __future__ import annotations

import functools

from gyroviz import __version__
from gyroviz.cli.common import add_param_args, params_from_args, print_json
from gyroviz.cli.response_cmd import add_sigma_args, sigma_from_args, write_csv


def register(sub) -> None:
    p = sub.add_parser("sweep", help="quasi-static sweep of sigma up and/or down (hysteresis, jumps)",
                       description="Step sigma up or down, carrying the state from each step to the next "
                                   "and running each until the amplitudes settle. phase_lag1/phase_lag2 are the "
                                   "phase lags Psi1, Psi2 (phi ~ a1 cos(p tau - Psi1)).")
    add_param_args(p)
    add_sigma_args(p, 41)
    p.add_argument("--direction", default="both", choices=("up", "down", "both"), help="default: both")
    p.add_argument("--model", default="slowflow", choices=("slowflow", "cubic", "exact"),
                   help="slow flow (fast) or the full equations of motion (default: slowflow)")
    p.add_argument("--chunk-tau", type=float, default=None, metavar="T",
                   help="settling check interval in tau (default 1/min(c1, c2); slow flow 4/min(c1, c2))")
    p.add_argument("--max-chunks", type=int, default=None, metavar="K",
                   help="chunks per step at most (default 20; slow flow 60)")
    p.add_argument("--tol", type=float, default=None,
                   help="settled when a1, a2 change less than this, relative (default 1e-3; slow flow 1e-5)")
    p.add_argument("--run-on", type=int, default=3, metavar="K",
                   help="a step still settling at the chunk cap (a slow transient, not a modulation) runs on "
                        "for up to K more times --max-chunks chunks (default 3)")
    p.add_argument("--rtol", type=float, default=1e-9, help="full models: relative tolerance (default 1e-9)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the directions on this dask scheduler (tcp://host:port)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local Dask cluster size (default: a thread per direction, at most the cores; the "
                        "slow flow runs here; 0: one direction after the other, here)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--csv", metavar="FILE", help="also write the sweep points as CSV")
    p.set_defaults(func=execute)


def execute(args) -> int:
    from gyroviz.core.parallel import Calls
    from gyroviz.core.sweep import sweep
    from gyroviz.errors import ParameterError

    if args.run_on < 0:
        raise ParameterError(f"--run-on {args.run_on} is not allowed: 0 or more")
    params = params_from_args(args)
    sigma = sigma_from_args(args)
    directions = ("up", "down") if args.direction == "both" else (args.direction,)
    # the directions are independent: one Dask task each, on the cluster the studies use (the
    # integrator releases the GIL, so a local cluster's threads share the cores); one bar. A
    # slow-flow sweep takes milliseconds a step: it runs here unless a scheduler is asked for
    workers = 0 if args.model == "slowflow" and args.workers is None else args.workers
    with Calls(args.scheduler, workers) as calls:
        sweeps = calls.run([functools.partial(sweep, params, sigma, d, args.model, chunk_tau=args.chunk_tau,
                                              max_chunks=args.max_chunks, tol=args.tol, run_on=args.run_on,
                                              rtol=args.rtol, progress=None if i == 0 else False)
                            for i, d in enumerate(directions)])
    records = [r for sw in sweeps for r in sw.records()]
    if args.csv:
        keys = ["direction", "sigma", "a1", "a2", "phase_lag1", "phase_lag2", "settled", "class", "tau",
                "a1_min", "a1_max", "a2_min", "a2_max"]
        flat = ({**r, "a1_min": r["a1_range"][0], "a1_max": r["a1_range"][1], "a2_min": r["a2_range"][0],
                 "a2_max": r["a2_range"][1]} for r in records)
        write_csv(args.csv, keys, ([r[k] if not isinstance(r[k], float) else repr(r[k]) for k in keys]
                                   for r in flat))
    if args.json:
        print_json({"points": records, "model": args.model, "params": params.to_dict(),
                    "elapsed_s": sum(sw.elapsed_s for sw in sweeps), "version": __version__})
        return 0
    print(f"gyroviz sweep: preset {args.preset}, model {args.model}, {len(sigma)} sigma in "
          f"[{sigma.min():.6g}, {sigma.max():.6g}]")
    for sw in sweeps:
        rec = sw.records()
        print(f"  {sw.direction}: {sw.elapsed_s:.3g} s, {int((~sw.settled).sum())} step(s) not settled "
              f"({sum(r['class'] == 'modulated' for r in rec)} modulated, "
              f"{sum(r['class'] == 'settling' for r in rec)} still settling)")
        print("     sigma          a1           a2        class       a1 range over the last chunk")
        for r in rec:
            print(f"    {r['sigma']:+.5e}  {r['a1']:.6e}  {r['a2']:.6e}  {r['class']:<10}  "
                  f"{r['a1_range'][0]:.4e} .. {r['a1_range'][1]:.4e}")
    if args.csv:
        print(f"  wrote {args.csv}")
    return 0
