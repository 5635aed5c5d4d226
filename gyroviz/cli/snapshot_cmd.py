"""`gyroviz snapshot FILE.rrd --out PNG`: a screenshot of the real viewer, headless."""

from __future__ import annotations

import time


def register(sub) -> None:
    p = sub.add_parser("snapshot", help="screenshot a saved .rrd in a headless Rerun viewer",
                       description="Render a saved .rrd in a headless Rerun viewer (software Vulkan where "
                                   "there is no GPU: apt-get install mesa-vulkan-drivers) and save a PNG.")
    p.add_argument("file", metavar="FILE.rrd", help="the saved viewer file (gyroviz run --save)")
    p.add_argument("--out", metavar="PNG", help="the PNG to write (required unless --list-views)")
    p.add_argument("--time", type=float, default=None, metavar="T",
                   help="time cursor: seconds on the strobe or t timeline, or a sample index with "
                        "--timeline sample (default: the end)")
    p.add_argument("--timeline", default=None, choices=("strobe", "t", "sample"),
                   help="timeline of --time and of the picture (default: strobe, the one Play uses, "
                        "else t): strobe shows one pose per drive period, t the true motion")
    p.add_argument("--size", default="1600x900", metavar="WxH", help="window size in points (default 1600x900)")
    p.add_argument("--view", default=None, metavar="NAME",
                   help="capture only this view, in any tab, at --size: its name or the start of exactly "
                        "one view's name (e.g. 'device 3D'); --list-views lists them")
    p.add_argument("--list-views", action="store_true", help="print the names of the file's views and exit")
    p.add_argument("--timeout", type=float, default=120.0, metavar="S", help="give up after S seconds (120)")
    p.set_defaults(func=run)


def run(args) -> int:
    from gyroviz.errors import ParameterError
    from gyroviz.viewer.snapshot import parse_size, snapshot

    if not args.timeout > 0:
        raise ParameterError(f"--timeout {args.timeout!r} is not allowed: a number of seconds > 0")
    if args.list_views:
        from gyroviz.viewer.snapshot import list_views

        for name, kind, origin in list_views(args.file, timeout=args.timeout):
            print(f"{name}\t{kind}\t{origin}")
        return 0
    if not args.out:
        raise ParameterError("--out PNG is required (the picture to write), unless --list-views")
    size = parse_size(args.size)
    t0 = time.perf_counter()
    out = snapshot(args.file, args.out, time_s=args.time, timeline=args.timeline, size=size, view=args.view,
                   timeout=args.timeout)
    print(f"gyroviz snapshot: wrote {out} ({out.stat().st_size / 1e3:.0f} kB) in {time.perf_counter() - t0:.1f} s")
    return 0
