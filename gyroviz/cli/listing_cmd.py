"""`gyroviz list [DIR]`: the recordings in a folder, complete or not."""

from __future__ import annotations

import math


def register(sub) -> None:
    p = sub.add_parser("list", help="list the MCAP recordings in a folder (default recordings/)",
                       description="A table of the recordings in DIR: file, date, preset, model, key "
                                   "parameters, duration, samples, and whether each is complete. "
                                   "Every file is read through with its CRCs checked.")
    p.add_argument("dir", nargs="?", default="recordings", metavar="DIR", help="folder (default recordings)")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=run)


def _g(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.3g}"


def table(infos) -> list[str]:
    head = ("file", "date", "preset", "model", "sigma", "f0", "c1", "c2", "omega_z", "duration", "samples", "state")
    rows = [head]
    for i in infos:
        state = "complete" if i.complete else f"INCOMPLETE ({i.status})"
        rows.append((i.path.name, i.created.strftime("%Y-%m-%d %H:%M:%S") if i.created else "-", i.preset or "-",
                     i.model or "-", *(_g(i.params.get(k, math.nan)) for k in ("sigma", "f0", "c1", "c2", "omega_z")),
                     "-" if not math.isfinite(i.duration_s) else f"{i.duration_s:.4g} s", f"{i.samples:,}", state))
    widths = [max(len(r[c]) for r in rows) for c in range(len(head))]
    return ["  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in rows]


def run(args) -> int:
    from gyroviz.cli.common import print_json
    from gyroviz.recording import list_recordings

    infos = list_recordings(args.dir)
    if args.json:
        print_json([i.to_dict() for i in infos])
        return 0
    if not infos:
        print(f"gyroviz list: no recordings in {args.dir}")
        return 0
    for line in table(infos):
        print(line)
    bad = [i for i in infos if not i.complete]
    for i in bad:
        if i.message:
            print(f"  {i.path.name}: {i.status}: {i.message}")
    print(f"{len(infos)} recording{'s' if len(infos) != 1 else ''} in {args.dir}, {len(bad)} incomplete")
    return 0
