"""`gyroviz view FILE.rrd`: open a saved viewer file (native viewer, or the web viewer)."""

from __future__ import annotations

import subprocess
import urllib.parse
from pathlib import Path

from gyroviz.errors import ParameterError, RecordingError


def register(sub) -> None:
    p = sub.add_parser("view", help="open a saved .rrd file in the Rerun viewer",
                       description="Open a saved .rrd file (from `gyroviz run`) in the native Rerun viewer; "
                                   "without a display, or with --serve, host the web viewer on localhost.")
    p.add_argument("file", metavar="FILE.rrd", help="the saved viewer file")
    p.add_argument("--serve", action="store_true", help="host the web viewer instead, until Ctrl-C")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDR", help="address --serve listens on (default 127.0.0.1)")
    p.add_argument("--web-port", type=int, default=9090, metavar="PORT", help="HTTP port of the web viewer (9090)")
    p.add_argument("--grpc-port", type=int, default=9877, metavar="PORT", help="gRPC port of the data server (9877)")
    p.set_defaults(func=run)


def run(args) -> int:
    from gyroviz.viewer.sink import has_display, rerun_executable

    path = Path(args.file)
    if path.suffix == ".mcap":
        raise ParameterError(f"{args.file!r} is an MCAP recording; show it with `gyroviz replay {args.file}`")
    if path.suffix not in (".rrd", ".rbl"):
        raise ParameterError(f"{args.file!r} is not allowed: a saved .rrd file (from gyroviz run) is needed")
    if not path.is_file():
        raise ParameterError(f"{args.file!r} does not exist")
    exe = rerun_executable()
    if not args.serve and has_display():
        subprocess.Popen([exe, str(path)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
        print(f"gyroviz view: opened {path} in the Rerun viewer")
        return 0
    why = "--serve" if args.serve else "no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    host = "127.0.0.1" if args.bind in ("0.0.0.0", "::") else args.bind
    url = f"rerun+http://{host}:{args.grpc_port}/proxy"
    print(f"gyroviz view: {why}: web viewer at http://{host}:{args.web_port}/?url={urllib.parse.quote(url, safe='')}")
    print("  (or take a picture: gyroviz snapshot FILE.rrd --out FILE.png); Ctrl-C stops")
    from gyroviz.viewer.sink import stop_process

    proc = subprocess.Popen([exe, str(path), "--serve-web", "--bind", args.bind, "--port", str(args.grpc_port),
                             "--web-viewer-port", str(args.web_port)], stdin=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        code = proc.wait()
    except KeyboardInterrupt:
        stop_process(proc)
        return 0
    if code:
        raise RecordingError(f"the rerun web server exited with code {code}")
    return 0
