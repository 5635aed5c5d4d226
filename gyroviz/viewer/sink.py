"""Where the logged data goes: a spawned viewer, an .rrd file, a web viewer, or a running viewer.

One decision, made before anything is simulated (so a bad `--connect` fails at once):

============================  =================================================================
flags                         sink
============================  =================================================================
(none), display present       spawn the native viewer (``rerun``) and stream to it
(none), no display            save ``recordings/NAME.rrd``; print the command that opens it
``--headless``                the same as no display
``--save FILE.rrd``           save FILE.rrd (written as FILE.rrd.part, renamed when complete)
``--serve``                   host the web viewer, bound to 127.0.0.1 (``--bind`` to change)
``--connect [URL]``           stream to a viewer that is already running
``--stdout``                  write the stream to stdout, for ``| rerun -``
============================  =================================================================

The flags are those of `rerun.script_add_args` (``--headless --connect --serve --url --save
--stdout``), so a rerun user's habits carry over; ``--connect`` also takes the URL directly.
``rr.spawn`` without a display blocks about 11 s and then drops the data, and the SDK's own
``serve_grpc`` / ``serve_web_viewer`` listen on 0.0.0.0, which is why the display is checked
first and ``--serve`` runs the ``rerun`` server itself with ``--bind``.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.parse
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gyroviz.errors import ParameterError, RecordingError
from gyroviz.files import publish

APPLICATION_ID = "gyroviz"
DEFAULT_VIEWER_PORT = 9876
DEFAULT_SERVE_PORT = 9877
DEFAULT_WEB_PORT = 9090


def add_viewer_args(parser: argparse.ArgumentParser) -> None:
    """Add the viewer-mode options (rerun's `script_add_args` flags, plus --bind and ports)."""
    g = parser.add_argument_group("viewer (default: spawn the Rerun viewer if there is a display, "
                                  "else save recordings/NAME.rrd)")
    g.add_argument("--headless", action="store_true",
                   help="do not show a viewer; save recordings/NAME.rrd instead")
    g.add_argument("--save", metavar="FILE.rrd", default=None,
                   help="save the viewer data to FILE.rrd (never overwrites)")
    g.add_argument("--serve", action="store_true",
                   help="host the web viewer (bound to 127.0.0.1) and serve until Ctrl-C")
    g.add_argument("--bind", default="127.0.0.1", metavar="ADDR",
                   help="address --serve listens on (default 127.0.0.1; 0.0.0.0 exposes it to the network)")
    g.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT, metavar="PORT",
                   help=f"HTTP port of --serve's web viewer (default {DEFAULT_WEB_PORT})")
    g.add_argument("--grpc-port", type=int, default=DEFAULT_SERVE_PORT, metavar="PORT",
                   help=f"gRPC port of --serve's data server (default {DEFAULT_SERVE_PORT})")
    g.add_argument("--serve-for", type=seconds, default=None, metavar="S",
                   help="with --serve: stop serving after S seconds (default: until Ctrl-C)")
    g.add_argument("--connect", nargs="?", const=True, default=None, metavar="URL",
                   help="stream to a running viewer (default URL rerun+http://127.0.0.1:9876/proxy)")
    g.add_argument("--url", default=None, help=argparse.SUPPRESS)  # rerun's spelling of --connect URL
    g.add_argument("--stdout", action="store_true", help="write the Rerun stream to stdout (pipe into `rerun -`)")


def seconds(text: str) -> float:
    """An argparse type: a finite number of seconds > 0 (``--serve-for``)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: a finite number of seconds > 0")
    return value


def has_display() -> bool:
    """True when a native viewer window can open: macOS/Windows, or DISPLAY/WAYLAND_DISPLAY set."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rerun_executable() -> str:
    """The `rerun` viewer binary of the running environment.

    The native binary inside the `rerun_cli` package comes first: the `rerun` script next to
    the interpreter is a Python wrapper that starts it as a child, and stopping the wrapper
    would leave the viewer running.
    """
    exe = "rerun.exe" if sys.platform == "win32" else "rerun"
    if os.environ.get("RERUN_CLI_PATH"):
        return os.environ["RERUN_CLI_PATH"]
    try:
        import rerun_cli

        native = Path(rerun_cli.__file__).parent / exe
        if native.is_file() and sys.platform != "darwin":
            return str(native)
    except ImportError:
        pass
    here = Path(sys.executable).parent / exe
    if here.exists():
        return str(here)
    found = shutil.which("rerun")
    if found is None:
        raise RecordingError("the `rerun` viewer executable is not installed in this environment; "
                             "pip install rerun-sdk")
    return found


def viewer_command(path: str | Path) -> str:
    """The shell command that opens a saved .rrd file."""
    return f"rerun {_quote(str(path))}"


def _quote(s: str) -> str:
    import shlex

    return shlex.quote(s)


@dataclass
class Sink:
    """An open Rerun recording stream and what to do when logging is done.

    Attributes
    ----------
    rec : rerun.RecordingStream
        Pass it as ``recording=`` to `log_run` and to ``rr.send_columns``.
    mode : str
        "spawn", "save", "serve", "connect" or "stdout".
    path : Path or None
        The .rrd file being written ("save" mode).
    url : str or None
        Where a viewer sees the data ("serve", "connect", "spawn").
    reason : str
        Why this mode was chosen, in words (printed).
    """

    rec: Any
    mode: str
    path: Path | None = None
    url: str | None = None
    reason: str = ""
    serve_for: float | None = None
    say: Callable[[str], None] = field(default=print, repr=False)
    _part: Path | None = field(default=None, repr=False)
    _server: subprocess.Popen | None = field(default=None, repr=False)
    _lock_fd: int | None = field(default=None, repr=False)  # holds the .rrd.part's lock: it is live
    _web_url: str | None = field(default=None, repr=False)
    _done: bool = field(default=False, repr=False)

    def send_blueprint(self, blueprint) -> None:
        """Make `blueprint` the active and default layout of this recording."""
        self.rec.send_blueprint(blueprint, make_active=True, make_default=True)

    def finish(self) -> None:
        """Flush everything; for a file, rename `.part` to the final name; say where to look.

        With --serve this blocks until Ctrl-C (or ``serve_for`` seconds), then stops the server.
        """
        if self._done:
            return
        self._done = True
        if self.mode == "save":
            assert self.path is not None and self._part is not None  # a "save" sink is made with both
            self.rec.flush()
            self.rec.disconnect()
            if self._lock_fd is not None:  # the data on the disk before the name appears (`publish`)
                try:
                    os.fdatasync(self._lock_fd)
                except OSError as exc:
                    self._unlock()
                    raise RecordingError(f"cannot write {self.path}: {exc.strerror or exc}; it is not published, "
                                         f"{self._part} may not be whole on the disk") from None
            self._unlock()
            publish(self._part, self.path)
            self.say(f"  {self.reason}: saved {self.path} ({self.path.stat().st_size / 1e6:.1f} MB)")
            self.say(f"  open it with:   {viewer_command(self.path)}     (or: gyroviz view {_quote(str(self.path))})")
            self.say(f"  a picture:      gyroviz snapshot {_quote(str(self.path))} --out {_quote(self.path.stem)}.png")
            return
        if self.mode == "stdout":
            self.rec.flush()
            return
        try:
            self.rec.flush(timeout_sec=30.0)
        except RuntimeError as exc:  # the viewer went away: say so, do not hang
            raise RecordingError(f"the viewer at {self.url} did not take the data: {exc}") from None
        if self.mode == "spawn":
            self.say(f"  shown in the Rerun viewer ({self.reason})")
        elif self.mode == "connect":
            self.say(f"  sent to the viewer at {self.url}")
        elif self.mode == "serve":
            self._serve()

    def abort(self) -> None:
        """Stop without publishing: a partial .rrd is removed (`gyroviz replay` redraws a run
        from its MCAP recording), a --serve server is stopped."""
        if self._done:
            return
        self._done = True
        try:
            self.rec.disconnect()
        except Exception:
            pass
        self._unlock()
        if self._part is not None:
            self._part.unlink(missing_ok=True)
        if self._server is not None:
            self._stop_server()

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> Sink:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.finish()
        else:
            self.abort()

    # --serve ----------------------------------------------------------------------------------
    def _serve(self) -> None:
        until = "" if self.serve_for is None else f" for {self.serve_for:g} s"
        self.say(f"  web viewer:     {self._web_url}")
        self.say(f"  serving{until} (gRPC {self.url}); Ctrl-C stops")
        sys.stdout.flush()
        assert self._server is not None  # a "serve" sink is made with its server
        try:
            wait_server(self._server, self.serve_for, self.say)
        finally:
            try:
                self.rec.disconnect()  # before the server goes, so the SDK has nothing left to send
            except Exception:
                pass
            self._stop_server()

    def _stop_server(self) -> None:
        if self._server is not None:
            stop_process(self._server)


def start_web_server(bind: str, grpc_port: int, web_port: int, file: str | Path | None = None):
    """Start ``rerun --serve-web`` on `bind` (its own session, silent), serving `file` if given.

    Returns (process, gRPC URL, web-viewer URL) once the gRPC port answers.
    """
    for port in (grpc_port, web_port):
        if _port_busy(bind, port):
            raise RecordingError(f"port {port} on {bind} is in use; choose another with --grpc-port / --web-port")
    cmd = [rerun_executable(), *([str(file)] if file is not None else []), "--serve-web", "--bind", bind,
           "--port", str(grpc_port), "--web-viewer-port", str(web_port)]
    server = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True, preexec_fn=_die_with_parent())
    host = "127.0.0.1" if bind in ("0.0.0.0", "::") else bind
    deadline = time.monotonic() + 15.0
    while not _port_busy(host, grpc_port):
        if server.poll() is not None or time.monotonic() > deadline:
            stop_process(server)
            raise RecordingError(f"the rerun web server did not start ({' '.join(cmd)})")
        time.sleep(0.1)
    url = f"rerun+http://{host}:{grpc_port}/proxy"
    return server, url, f"http://{host}:{web_port}/?url={urllib.parse.quote(url, safe='')}"


def _die_with_parent():
    """A `preexec_fn` that has the kernel stop the server when the process that started it
    dies, even by SIGKILL (Linux ``PR_SET_PDEATHSIG``): a server in its own session would
    otherwise keep serving and hold its ports. None elsewhere. The library is loaded here,
    in the parent, so the child between fork and exec makes only the system call."""
    if sys.platform != "linux":
        return None
    import ctypes
    import signal

    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    parent, sigterm = os.getpid(), int(signal.SIGTERM)

    def preexec() -> None:  # pragma: no cover - runs in the child
        prctl(1, sigterm, 0, 0, 0)  # PR_SET_PDEATHSIG
        if os.getppid() != parent:  # the parent died before the request took effect
            os._exit(1)

    return preexec


def wait_server(server: subprocess.Popen, seconds: float | None, say: Callable[[str], None]) -> None:
    """Wait for Ctrl-C, SIGTERM or `seconds`; the caller stops the server (it runs in its own
    session, so a plain kill of this process would leave it serving)."""
    import signal

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: SIGTERM keeps its handler
        previous = False
    try:
        server.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        pass
    except KeyboardInterrupt:
        say("  stopped serving")
    finally:
        if previous is not False:
            signal.signal(signal.SIGTERM, previous)


def stop_process(proc: subprocess.Popen) -> None:
    """Stop a viewer started with ``start_new_session=True``, with any child it started."""
    import signal

    for sig, wait in ((signal.SIGTERM, 5), (signal.SIGKILL, 5)):
        if proc.poll() is not None:
            break
        try:
            os.killpg(proc.pid, sig) if hasattr(os, "killpg") else proc.send_signal(sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
    try:  # a child of a wrapper may outlive it: the group goes too
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError, AttributeError, OSError):
        pass


def deferred(args: argparse.Namespace) -> bool:
    """True when the viewer flags ask for no live viewer and no file (no display, or
    ``--headless``, without ``--save``, ``--serve``, ``--connect``, ``--stdout``): then the
    .rrd is not written, since ``gyroviz view NAME.mcap`` rebuilds it from the recording."""
    opt = lambda key: getattr(args, key, None)  # noqa: E731
    if opt("save") is not None or opt("serve") or opt("connect") is not None or opt("url") or opt("stdout"):
        return False
    return bool(opt("headless")) or not has_display()


def open_sink(args: argparse.Namespace, name: str, *, blueprint=None, recordings_dir: str | Path = "recordings",
              application_id: str = APPLICATION_ID, say: Callable[[str], None] = print) -> Sink:
    """Open the Rerun sink that the viewer flags of `args` ask for (see the module doc).

    The same as ``plan_sink(args, name, ...).open(blueprint)``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of `add_viewer_args` (missing ones count as unset).
    name : str
        Run name: the recording id and, without a display, ``recordings_dir/NAME.rrd``.
    blueprint : rerun.blueprint.Blueprint, optional
        Default layout; it can also be sent later with `Sink.send_blueprint`.
    recordings_dir : path
        Folder of the automatic .rrd (created if needed).
    say : callable
        Where the messages go (one line each).

    Returns
    -------
    Sink
        Use it as a context manager, or call `finish` (or `abort` on failure).

    Raises
    ------
    RecordingError
        The .rrd exists already, or nothing listens at the --connect URL.
    """
    return plan_sink(args, name, recordings_dir=recordings_dir, application_id=application_id, say=say).open(blueprint)


@dataclass
class SinkPlan:
    """A sink decided and checked, not yet open: what `plan_sink` returns.

    Every check that can fail has been made (a --save file is reserved as its ``.part``, a
    --connect URL answers, a --serve server runs), but rerun is not imported yet, so the
    import can overlap other work (the integration). `open` makes the `Sink`; `abort`
    releases what was reserved.
    """

    mode: str
    name: str
    application_id: str
    say: Callable[[str], None] = field(default=print, repr=False)
    path: Path | None = None
    url: str | None = None
    reason: str = ""
    serve_for: float | None = None
    _part: Path | None = field(default=None, repr=False)
    _lock_fd: int | None = field(default=None, repr=False)
    _server: subprocess.Popen | None = field(default=None, repr=False)
    _web_url: str | None = field(default=None, repr=False)

    def open(self, blueprint=None) -> Sink:
        """Import rerun, create the recording stream and connect it to the planned sink."""
        import rerun as rr

        rec = rr.RecordingStream(self.application_id, recording_id=self.name)
        say = self.say
        if self.mode == "connect":
            rec.connect_grpc(self.url, default_blueprint=blueprint)
            return Sink(rec, "connect", url=self.url, reason=self.reason, say=say)
        if self.mode == "serve":
            rec.connect_grpc(self.url, default_blueprint=blueprint)
            return Sink(rec, "serve", url=self.url, reason=self.reason, serve_for=self.serve_for, say=say,
                        _server=self._server, _web_url=self._web_url)
        if self.mode == "stdout":
            rec.stdout(default_blueprint=blueprint)
            return Sink(rec, "stdout", reason=self.reason, say=say)
        if self.mode == "spawn":
            rr.spawn(port=DEFAULT_VIEWER_PORT, connect=True, hide_welcome_screen=True,
                     executable_path=rerun_executable(), recording=rec, default_blueprint=blueprint)
            return Sink(rec, "spawn", url=self.url, reason=self.reason, say=say)
        assert self._part is not None  # a "save" plan has reserved its file
        try:
            rec.save(self._part, default_blueprint=blueprint)
        except Exception as exc:
            self.abort()
            raise RecordingError(f"cannot write {self.path}: {exc}") from None
        return Sink(rec, "save", path=self.path, reason=self.reason, say=say, _part=self._part,
                    _lock_fd=self._lock_fd)

    def abort(self) -> None:
        """Release the reserved ``.part`` and stop a started server (the plan is not opened)."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None
        if self._part is not None:
            self._part.unlink(missing_ok=True)
            self._part = None
        if self._server is not None:
            stop_process(self._server)
            self._server = None


def abort(sink: Sink | None, plan: SinkPlan | None) -> None:
    """After a failure: abort the open `sink`, else release what `plan` reserved."""
    if sink is not None:
        sink.abort()
    elif plan is not None:
        plan.abort()


def plan_sink(args: argparse.Namespace, name: str, *, recordings_dir: str | Path = "recordings",
              application_id: str = APPLICATION_ID, say: Callable[[str], None] = print) -> SinkPlan:
    """Decide and check the sink of `args` without importing rerun (see `SinkPlan`).

    Parameters and errors are those of `open_sink`.
    """
    opt = lambda key, default=None: getattr(args, key, default)  # noqa: E731
    plan = lambda mode, **kw: SinkPlan(mode, name, application_id, say, **kw)  # noqa: E731
    connect = opt("connect")
    if connect is not None or opt("url"):
        url = _grpc_url(connect if isinstance(connect, str) else opt("url"))
        _require_listening(url)
        return plan("connect", url=url, reason="--connect")
    if opt("serve"):
        bind = str(opt("bind") or "127.0.0.1")
        server, url, web = start_web_server(bind, int(opt("grpc_port") or DEFAULT_SERVE_PORT),
                                            int(opt("web_port") or DEFAULT_WEB_PORT))
        return plan("serve", url=url, reason=f"--serve on {bind}", serve_for=opt("serve_for"), _server=server,
                    _web_url=web)
    if opt("stdout"):
        return plan("stdout", reason="--stdout")
    save = opt("save")
    if save is None and not opt("headless") and has_display():
        return plan("spawn", url=f"rerun+http://127.0.0.1:{DEFAULT_VIEWER_PORT}/proxy", reason="display found")
    if save is not None:
        path, reason = Path(save), f"--save {save}"
        if path.suffix != ".rrd":
            raise ParameterError(f"--save {save!r} is not allowed: the file name must end in .rrd")
    else:
        path = Path(recordings_dir) / f"{name}.rrd"
        reason = "--headless" if opt("headless") else "no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    part, fd = _reserve_file(path, "choose another --save name" if save is not None
                             else "choose another --name, or --save FILE.rrd")
    return plan("save", path=path, reason=reason, _part=part, _lock_fd=fd)


def _reserve_file(path: Path, hint: str) -> tuple[Path, int]:
    """Create ``PATH.part`` exclusively and hold its lock; refuse an existing `path` (saying `hint`)."""
    from gyroviz.filelock import hold

    part = path.with_name(path.name + ".part")
    if path.exists():
        raise RecordingError(f"{path} exists; it is never overwritten: {hint}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise RecordingError(f"cannot write {path}: {path.parent} is not a folder (a file of that name "
                             "is in the way)") from None
    except OSError as exc:
        raise RecordingError(f"cannot write {path}: cannot create {path.parent}: {exc.strerror or exc}") from None
    if not path.parent.is_dir():
        raise RecordingError(f"cannot write {path}: {path.parent} is not a folder")
    try:
        fd = os.open(part, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        raise RecordingError(f"{part} exists (another run writing it, or an interrupted one); "
                             "delete it or choose another name") from None
    except OSError as exc:
        raise RecordingError(f"cannot write {path}: {exc.strerror or exc}") from None
    hold(fd)  # `gyroviz list` and `clean` see the .rrd.part is live
    return part, fd


def _grpc_url(value: str | None) -> str:
    if not value:
        return f"rerun+http://127.0.0.1:{DEFAULT_VIEWER_PORT}/proxy"
    if value.isdigit():
        return f"rerun+http://127.0.0.1:{value}/proxy"
    if not value.startswith(("rerun://", "rerun+http://", "rerun+https://")):
        raise ParameterError(f"--connect {value!r} is not allowed: a port or a URL like "
                             f"rerun+http://127.0.0.1:{DEFAULT_VIEWER_PORT}/proxy")
    return value


def _require_listening(url: str, timeout: float = 2.0) -> None:
    parts = urllib.parse.urlsplit(url.replace("rerun+", "", 1).replace("rerun://", "https://", 1))
    host, port = parts.hostname or "127.0.0.1", parts.port or (443 if parts.scheme == "https" else 80)
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError:
        raise RecordingError(f"no viewer listens at {url}; start one with `rerun` (or drop --connect)") from None


def _port_busy(host: str, port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1" if host in ("0.0.0.0", "::") else host, port), timeout=0.3).close()
        return True
    except OSError:
        return False
