"""`gyroviz movie`: an MP4 (and GIF) of a run for slides: the strobed, exaggerated 3D device
beside the phi/theta envelopes with a moving cursor."""

from __future__ import annotations

import sys
import time

from gyroviz.cli.common import (
    add_param_args,
    add_solver_args,
    params_from_args,
    tau_end_from_args,
)

PROGRESS_EVERY_S = 3.0


def register(sub) -> None:
    p = sub.add_parser(
        "movie", help="write an MP4 (and GIF) of a run: 3D device and envelopes with a moving cursor",
        description="Simulate a run (or load FILE.mcap) and render a video for slides: the device in 3D "
                    "(strobed: the carrier shown at --carrier-hz, the envelope at its true pace; angles "
                    "exaggerated, labelled) beside the phi and theta envelopes with a moving cursor.")
    p.add_argument("recording", nargs="?", default=None, metavar="FILE.mcap",
                   help="a recording to render instead of simulating")
    p.add_argument("--out", required=True, metavar="FILE.mp4", help="the MP4 to write (never overwritten)")
    p.add_argument("--gif", default=None, metavar="FILE.gif", help="also write a GIF (<= 15 fps, <= 640 px wide)")
    p.add_argument("--size", default="1280x720", metavar="WxH", help="frame size in pixels (default 1280x720)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    p.add_argument("--duration", type=float, default=10.0, metavar="S", help="clip length in seconds (default 10)")
    p.add_argument("--start", type=float, default=None, metavar="T", help="first true time shown, s (default 0)")
    p.add_argument("--end", type=float, default=None, metavar="T", help="last true time shown, s (default the end)")
    p.add_argument("--carrier-hz", type=float, default=1.0, metavar="HZ",
                   help="apparent rate of the drive carrier on screen (default 1)")
    p.add_argument("--exaggerate", default="auto", metavar="K",
                   help="factor on phi and theta in the 3D drawing (default auto; 1 = true scale)")
    add_param_args(p)
    add_solver_args(p)
    p.set_defaults(func=run)


class _Progress:
    """A line every few seconds (rewritten in place on a terminal)."""

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.stream.isatty()
        self.start = self.last = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if now - self.last < (0.5 if self.tty else PROGRESS_EVERY_S) and done < total:
            return
        self.last = now
        rate = done / max(now - self.start, 1e-9)
        eta = (total - done) / rate if rate > 0 else float("nan")
        line = f"  frame {done}/{total} ({100 * done / total:.0f} %), {rate:.1f} frames/s, eta {eta:.0f} s"
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        if self.tty and done >= total:
            self.stream.write("\n")
        self.stream.flush()


def run(args) -> int:
    from gyroviz.movie import MovieSpec, check_outputs, parse_size, render_movie
    from gyroviz.core.exaggeration import parse_factor

    t_wall = time.perf_counter()
    w, h = parse_size(args.size)
    parse_factor(args.exaggerate, 1.0, "--exaggerate")
    check_outputs(args.out, args.gif)  # before any work
    spec = MovieSpec(width=w, height=h, fps=args.fps, duration_s=args.duration, start_s=args.start,
                     end_s=args.end, carrier_hz=args.carrier_hz, exaggerate=args.exaggerate)
    envelope = None
    if args.recording:
        from gyroviz.recording import load

        rec = load(args.recording)
        run_, envelope, title = rec.run, rec.envelope, rec.name
    else:
        from gyroviz.core.simulate import simulate
        from gyroviz.presets import get_preset

        params = params_from_args(args)
        run_ = simulate(params, tau_end_from_args(args), model=args.model,
                        samples_per_period=args.samples_per_period, rtol=args.rtol, atol=args.atol)
        title = f"preset {get_preset(args.preset).name}" if not (args.config or args.sets) else "custom run"
        print(f"gyroviz movie: simulated {len(run_):,} samples (t = {run_.t[-1]:.4g} s) in "
              f"{time.perf_counter() - t_wall:.1f} s")
    print(f"gyroviz movie: rendering {spec.frames} frames of {w}x{h} at {spec.fps:g} fps to {args.out}", flush=True)
    res = render_movie(run_, args.out, spec, envelope=envelope, gif=args.gif, title=title, progress=_Progress())
    print(f"  3D: {res.label}")
    print(f"  wrote {res.path} ({res.path.stat().st_size / 1e6:.1f} MB){f' and {res.gif}' if res.gif else ''}: "
          f"{res.frames} frames in {res.elapsed_s:.1f} s ({res.render_fps:.1f} frames/s)")
    print(f"  done in {time.perf_counter() - t_wall:.1f} s")
    return 0
