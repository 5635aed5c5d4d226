"""`gyroviz view FILE.rrd`: open a saved viewer file (native viewer, or the web viewer)."""

from __future__ import annotations

import subprocess
from pathlib import Path

from gyroviz.errors import ParameterError, RecordingError
from gyroviz.viewer.sink import seconds


def register(sub) -> None:
    p = sub.add_parser("view", help="open a saved .rrd, or a recording (.mcap) drawn for the viewer, in Rerun",
                       description="Open a saved .rrd file (from `gyroviz run`) in the native Rerun viewer; "
                                   "without a display, or with --serve, host the web viewer on localhost.")
    p.add_argument("file", metavar="FILE.rrd", help="the saved viewer file, or a recording NAME.mcap (its "
                   "NAME.rrd is rebuilt from it when missing)")
    p.add_argument("--serve", action="store_true", help="host the web viewer instead, until Ctrl-C")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDR", help="address --serve listens on (default 127.0.0.1)")
    p.add_argument("--web-port", type=int, default=9090, metavar="PORT", help="HTTP port of the web viewer (9090)")
    p.add_argument("--grpc-port", type=int, default=9877, metavar="PORT", help="gRPC port of the data server (9877)")
    p.add_argument("--serve-for", type=seconds, default=None, metavar="S",
                   help="stop serving after S seconds (default: until Ctrl-C)")
    p.set_defaults(func=execute)


def execute(args) -> int:
    from gyroviz.viewer.sink import has_display, rerun_executable, start_web_server, stop_process, wait_server

    path = Path(args.file)
    if path.suffix == ".mcap":  # its viewer file, rebuilt from the recording if it is not there
        from gyroviz.cli.rebuild import rrd_for

        path = rrd_for(path)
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
    server, _, web = start_web_server(args.bind, args.grpc_port, args.web_port, file=path)
    try:
        until = "" if args.serve_for is None else f" for {args.serve_for:g} s"
        print(f"gyroviz view: {why}: web viewer at {web}")
        print(f"  serving {path}{until}; Ctrl-C stops (or take a picture: gyroviz snapshot {path} --out PICTURE.png)",
              flush=True)
        wait_server(server, args.serve_for, print)
        code = server.poll()
    finally:
        stop_process(server)
    if code:
        raise RecordingError(f"the rerun web server exited with code {code}")
    return 0
