"""`gyroviz response`: the steady-state frequency response of the slow flow, with stability."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from gyroviz import __version__
from gyroviz.cli.common import add_param_args, params_from_args, print_json
from gyroviz.errors import ParameterError
from gyroviz.files import replacing

SIGMA_MIN, SIGMA_MAX = -3e-4, 3e-4


def add_sigma_args(parser, points: int) -> None:
    """--sigma | --sigma-min/--sigma-max/--points."""
    g = parser.add_argument_group("detuning sigma (drive frequency p = 1 + sigma)")
    g.add_argument("--sigma", type=float, metavar="S", help="one detuning instead of a range")
    g.add_argument("--sigma-min", type=float, metavar="A", help=f"start of the range (default {SIGMA_MIN:g})")
    g.add_argument("--sigma-max", type=float, metavar="B", help=f"end of the range (default {SIGMA_MAX:g})")
    g.add_argument("--points", type=int, metavar="N", help=f"sigma points in the range, >= 2 (default {points})")
    parser.set_defaults(default_points=points)


def sigma_from_args(args) -> np.ndarray:
    """The detunings: ``[--sigma]``, or ``--points`` evenly spaced in [--sigma-min, --sigma-max]."""
    given = [f"--{k.replace('_', '-')}" for k in ("sigma_min", "sigma_max", "points") if getattr(args, k) is not None]
    for name, v in (("--sigma", args.sigma), ("--sigma-min", args.sigma_min), ("--sigma-max", args.sigma_max)):
        if v is not None and not np.isfinite(v):
            raise ParameterError(f"{name} {v} is not allowed: a finite number")
    if args.sigma is not None:
        if given:
            raise ParameterError(f"--sigma with {'/'.join(given)} is not allowed: give one detuning (--sigma) "
                                 "or a range (--sigma-min/--sigma-max/--points), not both")
        return np.array([args.sigma])
    lo = SIGMA_MIN if args.sigma_min is None else args.sigma_min
    hi = SIGMA_MAX if args.sigma_max is None else args.sigma_max
    n = args.default_points if args.points is None else args.points
    if n < 2:
        raise ParameterError(f"--points {n} is not allowed: at least 2 for a range (--sigma S for one detuning)")
    if not lo < hi:
        raise ParameterError(f"--sigma-min {lo:g} --sigma-max {hi:g} is not allowed: "
                             "the minimum must be below the maximum")
    return np.linspace(lo, hi, n)


def write_csv(path: str, header: list[str], rows) -> None:
    """Write a CSV completely or not at all (a .part file renamed when done)."""
    target = Path(path)
    if target.parent and not target.parent.exists():
        raise ParameterError(f"--csv {path!r} is not allowed: the directory {str(target.parent)!r} does not exist")
    try:
        with replacing(target) as part, open(part, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(rows)
    except OSError as exc:
        raise ParameterError(f"--csv {path!r} cannot be written: {exc.strerror or exc}") from None


def register(sub) -> None:
    p = sub.add_parser("response", help="steady-state amplitudes vs detuning, with stability and folds",
                       description="Every steady state of the slow flow (docs/equations.md §5) at each sigma, "
                                   "its stability (slow-flow Jacobian eigenvalues), the fold (jump) points "
                                   "and the Hopf points. psi1/psi2 are the constant phase lags Psi1, Psi2 "
                                   "(phi ~ a1 cos(p tau - Psi1)).")
    add_param_args(p)
    add_sigma_args(p, 601)
    p.add_argument("--method", default="auto", choices=("auto", "polynomial", "continuation"),
                   help="polynomial roots (j4 = 0 only) or arclength continuation (default: auto)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--csv", metavar="FILE", help="also write every steady state as CSV")
    p.set_defaults(func=run)


def _point(s, a1, a2) -> dict:
    return {"sigma": float(s), "a1": float(a1), "a2": float(a2)}


def run(args) -> int:
    from gyroviz.core.response import frequency_response

    params = params_from_args(args)
    b = frequency_response(params, sigma_from_args(args), method=args.method, backbone=False)
    if args.csv:
        write_csv(args.csv, ["sigma", "a1", "a2", "psi1", "psi2", "stable", "branch", "growth"],
                  ((repr(float(s)), repr(float(a)), repr(float(c)), repr(float(p1)), repr(float(p2)), int(st),
                    int(br), repr(float(g)))
                   for s, a, c, p1, p2, st, br, g in zip(b.sigma, b.a1, b.a2, b.Psi1, b.Psi2, b.stable,
                                                        b.branch, b.growth)))
    mv = b.multivalued()
    if args.json:
        print_json({
            "points": b.records(),
            "folds": [_point(*f) for f in b.folds],
            "hopf": [_point(*h) for h in b.hopf],
            "multivalued": list(mv) if mv else None,
            "method": b.method, "params": params.to_dict(), "version": __version__,
        })
        return 0
    sig, counts = b.count()
    print(f"gyroviz response: preset {args.preset}, {len(sig)} sigma in [{sig[0]:.6g}, {sig[-1]:.6g}], "
          f"{len(b)} steady states ({b.method}), {int(b.stable.sum())} stable")
    if counts.max() > 1:
        print(f"  multi-valued for sigma in [{mv[0]:.6g}, {mv[1]:.6g}] (up to {counts.max()} states here)")
    else:
        print("  one state at every sigma here" + (f" (multi-valued for sigma in [{mv[0]:.6g}, {mv[1]:.6g}])"
                                                    if mv else ": the response is unique"))
    none = np.setdiff1d(sig, b.sigma[b.stable])
    if len(none):
        print(f"  no stable steady state at {len(none)} sigma in [{none[0]:.6g}, {none[-1]:.6g}]: "
              "the motion there stays modulated (see the Hopf points)")
    for f in b.folds:
        print(f"  fold (jump) at sigma = {f[0]:+.6e}: a1 = {f[1]:.6g}, a2 = {f[2]:.6g}")
    for h in b.hopf:
        print(f"  Hopf at sigma = {h[0]:+.6e}: a1 = {h[1]:.6g}, a2 = {h[2]:.6g} (amplitude modulation begins)")
    i = int(np.argmax(b.a1))
    print(f"  largest a1 = {b.a1[i]:.6g} at sigma = {b.sigma[i]:+.6e} ({'stable' if b.stable[i] else 'unstable'})")
    if args.csv:
        print(f"  wrote {args.csv}")
    return 0
