"""`gyroviz list [DIR]`: the recordings in a folder, complete or not."""

from __future__ import annotations

import math


def register(sub) -> None:
    p = sub.add_parser("list", help="list the MCAP recordings in a folder (default recordings/)",
                       description="A table of the recordings in DIR: file, date, preset, model, key "
                                   "parameters, duration, samples, size, and whether each is complete; "
                                   "also the viewer's .rrd files and unfinished .part files of both kinds. "
                                   "Every MCAP file is read through with its CRCs checked; a file still "
                                   "being written is shown as live, with its writer's PID, and not read.")
    p.add_argument("dir", nargs="?", default="recordings", metavar="DIR", help="folder (default recordings)")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=execute)


def _g(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.3g}"


def megabytes(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def state_of(i) -> str:
    if i.live:
        return f"LIVE (PID {i.pid})" if i.pid else "LIVE"
    if i.kind == "rrd":
        return "viewer file" if i.complete else f"INCOMPLETE ({i.status})"
    return "complete" if i.complete else f"INCOMPLETE ({i.status})"


def table(infos) -> list[str]:
    head = ("file", "date", "preset", "model", "sigma", "f0", "c1", "c2", "omega_z", "duration", "samples", "size",
            "state")
    rows: list[tuple[str, ...]] = [head]
    for i in infos:
        rrd = i.kind == "rrd"
        rows.append((i.path.name, i.created.strftime("%Y-%m-%d %H:%M:%S") if i.created else "-", i.preset or "-",
                     i.model or "-", *(_g(i.params.get(k, math.nan)) for k in ("sigma", "f0", "c1", "c2")),
                     f"{i.rate} profile" if i.rate else _g(i.params.get("omega_z", math.nan)),
                     "-" if not math.isfinite(i.duration_s) else f"{i.duration_s:.4g} s",
                     "-" if rrd else f"{i.samples:,}", megabytes(i.size), state_of(i)))
    widths = [max(len(r[c]) for r in rows) for c in range(len(head))]
    return ["  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in rows]


def execute(args) -> int:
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
    mcap = [i for i in infos if i.kind == "mcap"]
    rrd = [i for i in infos if i.kind == "rrd"]
    print(f"{len(mcap)} recording{'s' if len(mcap) != 1 else ''} ({megabytes(sum(i.size for i in mcap))}) and "
          f"{len(rrd)} viewer file{'s' if len(rrd) != 1 else ''} ({megabytes(sum(i.size for i in rrd))}) in "
          f"{args.dir}, {len(bad)} incomplete; 'gyroviz clean {args.dir}' frees space")
    return 0
