"""Headless screenshots of the real Rerun viewer, for slides and tests.

A headless ``rerun`` process (no window; on a machine without GPU it renders with Mesa's
software Vulkan, package ``mesa-vulkan-drivers``) opens the .rrd; the time cursor is put
at `time`, and screenshots are taken until two in a row are identical: the viewer fetches
chunks lazily, so the first frames of a large file are still filling in.

One view (`view=`) is captured by maximising it in the viewer's blueprint, with the top and
time panels hidden, whatever tab it sits in; the window is then made larger by the view's
frame (its title bar and margins), so the PNG of the view has the size asked for.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import socket
import struct
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from gyroviz.errors import ParameterError, RecordingError
from gyroviz.files import replacing


class SnapshotError(RecordingError):
    """The headless viewer could not render (no Vulkan driver, a crash, a timeout)."""


VULKAN_HINT = ("headless screenshots need a Vulkan driver; on Debian/Ubuntu without a GPU: "
               "apt-get install mesa-vulkan-drivers")


def parse_size(text: str) -> tuple[int, int]:
    """'1600x900' -> (1600, 900)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ParameterError(f"--size {text!r} is not allowed: WIDTHxHEIGHT in points, e.g. 1600x900") from None
    if not (200 <= w <= 8000 and 200 <= h <= 8000):
        raise ParameterError(f"--size {text!r} is not allowed: each side between 200 and 8000 points")
    return w, h


def vulkan_available() -> tuple[bool, str]:
    """Whether a Vulkan ICD (driver manifest) is installed, and where it was looked for."""
    dirs = [d for d in (os.environ.get("VK_ICD_FILENAMES", ""), os.environ.get("VK_DRIVER_FILES", "")) if d]
    if dirs:
        return True, "VK_ICD_FILENAMES"
    roots = ["/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d"]
    found = any(Path(r).is_dir() and any(Path(r).glob("*.json")) for r in roots)
    return found, ", ".join(roots)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# window minus view, in points, of a maximised view with the top and time panels hidden
# (measured on rerun 0.41: the view's title bar and the margins); corrected after one try
VIEW_FRAME = (7, 71)


def snapshot(rrd: str | Path, out: str | Path, *, time_s: float | None = None, timeline: str | None = None,
             size: tuple[int, int] = (1600, 900), view: str | None = None, timeout: float = 120.0,
             max_size: int | None = None) -> Path:
    """Render `rrd` in a headless viewer and write a PNG screenshot to `out`.

    Parameters
    ----------
    rrd : path
        A saved recording (``gyroviz run --save``).
    out : path
        PNG to write (written as ``out.part`` and renamed when complete).
    time_s : float, optional
        Time cursor on `timeline` (seconds for the duration timelines ``strobe`` and ``t``, an
        index for ``sample``); default the end of the recording.
    timeline : {"strobe", "t", "sample"}, optional
        Timeline of the cursor and of the picture; default ``strobe`` (the one Play uses: one
        pose per drive period) when the recording has it, else ``t`` (the true motion).
    size : (int, int)
        Size of the picture in points: of the window, or of the one view asked for (the PNG
        may have more pixels on a HiDPI setting).
    view : str, optional
        Name of one view to capture instead of the whole window: its exact name, or the start
        of exactly one view's name (`list_views` lists them). Views in background tabs work;
        the name of a tab captures the whole tab at `size`.
    timeout : float
        Give up after this many seconds.
    max_size : int, optional
        Longest side of the PNG in pixels (scaled down to fit).

    Returns
    -------
    Path
        `out`.

    Raises
    ------
    ParameterError
        No such file or view, a time outside the recording.
    SnapshotError
        No Vulkan driver, or the viewer failed or timed out.
    """
    rrd, out = Path(rrd), Path(out)
    _check_rrd(rrd)
    deadline = time.monotonic() + timeout
    frame = VIEW_FRAME if view else (0, 0)
    for attempt in range(2):
        window = (size[0] + frame[0], size[1] + frame[1])
        with _viewer(rrd, window, deadline) as (client, proc, log), _viewer_errors():
            state = _wait_recording(client, proc, deadline, log)
            view_id = None
            if view:
                target = find_view(_views(client, deadline) + _tabs(client), view)
                if target.view_class == TAB:  # the whole window shows the tab
                    _show_tab(client, target.view_id)
                else:
                    view_id = target.view_id
                    _maximise(client, view_id)
            _set_time(client, state, timeline, time_s)
            png = _stable_png(client, proc, deadline, log, view_id, max_size)
        got = png_size(png)
        if not view or max_size is not None or got == size or attempt == 1:
            break
        # a frame other than the measured one (another viewer version): resize once to fit
        frame = (window[0] - got[0], window[1] - got[1])
    out.parent.mkdir(parents=True, exist_ok=True)
    with replacing(out) as part:
        part.write_bytes(png)
    return out


def list_views(rrd: str | Path, *, timeout: float = 120.0) -> list[tuple[str, str, str]]:
    """(name, kind, origin) of every view in the layout of `rrd`, as the viewer reports it, and
    of every named tab (kind "tab": a snapshot of it shows the whole tab)."""
    rrd = Path(rrd)
    _check_rrd(rrd)
    deadline = time.monotonic() + timeout
    with _viewer(rrd, (1280, 720), deadline) as (client, proc, log), _viewer_errors():
        _wait_recording(client, proc, deadline, log)
        views = _views(client, deadline) + _tabs(client)
    return sorted(((v.name, v.view_class, v.origin) for v in views), key=lambda v: v[0])


def _views(client, deadline: float, settle: float = 1.0) -> list:
    """The views of the layout once the blueprint has arrived (the list stops changing)."""
    start = time.monotonic()
    last, since = None, time.monotonic()
    while True:
        views = client.get_state().views
        key = sorted(v.view_id for v in views)
        if key != last:
            last, since = key, time.monotonic()
        now = time.monotonic()
        if (views and now - since >= settle) or now > deadline or (not views and now - start > 10 * settle):
            return views
        time.sleep(0.2)


def find_view(views, name: str):
    """The view named `name`, or the one whose name starts with it; one clear error otherwise."""
    exact = [v for v in views if v.name == name]
    if len(exact) == 1:
        return exact[0]
    start = [v for v in views if v.name.startswith(name)]
    if len(start) == 1 and not exact:
        return start[0]
    listed = "; ".join(repr(v.name) for v in sorted(views, key=lambda v: v.name))
    what = "matches several views" if (exact or start) else "is not in the layout"
    raise ParameterError(f"view {name!r} {what}; give one of: {listed}")


def png_size(png: bytes) -> tuple[int, int]:
    """(width, height) from a PNG's header."""
    if png[:8] != b"\x89PNG\r\n\x1a\n" or len(png) < 24:
        raise SnapshotError("the viewer returned no PNG image")
    return struct.unpack(">II", png[16:24])


def _check_rrd(rrd: Path) -> None:
    if not rrd.is_file():
        raise ParameterError(f"{str(rrd)!r} is not a file; give a saved .rrd recording")
    with open(rrd, "rb") as f:
        if f.read(3) != b"RRF":  # the viewer would only say so in its log, after the timeout
            raise ParameterError(f"{str(rrd)!r} is not a Rerun .rrd file (no RRF header)")
    ok, where = vulkan_available()
    if not ok:
        raise SnapshotError(f"no Vulkan driver found ({where}); {VULKAN_HINT}")


@contextlib.contextmanager
def _viewer_errors():
    """A request the viewer refuses (its control API raises ConnectionError) as one line."""
    try:
        yield
    except ConnectionError as exc:
        first = next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), "no detail")
        raise SnapshotError(f"the headless viewer refused a request: {first[:200]}") from None


class _viewer:
    """A headless viewer with `rrd` open: ``with _viewer(...) as (client, proc, log)``."""

    def __init__(self, rrd: Path, window: tuple[int, int], deadline: float):
        self.rrd, self.window, self.deadline = rrd, window, deadline

    def __enter__(self):
        from rerun.experimental import ViewerClient

        from gyroviz.viewer.sink import rerun_executable

        port = _free_port()
        cmd = [rerun_executable(), "--headless", "--port", str(port), "--window-size",
               f"{self.window[0]}x{self.window[1]}", "--hide-welcome-screen", "--memory-limit", "75%"]
        self.log = tempfile.TemporaryFile()
        env = {**os.environ, "NO_COLOR": "1", "RUST_LOG_STYLE": "never"}  # plain text for error lines
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=self.log, stderr=self.log,
                                     start_new_session=True, env=env)
        try:
            client = _connect(ViewerClient, port, self.proc, self.deadline, self.log)
            client.open(str(self.rrd.resolve()))
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return client, self.proc, self.log

    def __exit__(self, *exc) -> None:
        from gyroviz.viewer.sink import stop_process

        stop_process(self.proc)
        self.log.close()


TAB = "tab"


@dataclass(frozen=True)
class _Tab:
    """A named container of the layout (a tab), listed and captured like a view."""

    view_id: str
    name: str
    origin: str = ""
    view_class: str = TAB


def _tabs(client) -> list[_Tab]:
    """The named containers of the layout (tabs such as "runs" or "differences ...")."""
    doc = client.get_blueprint().blueprint
    out = []
    for path, value in doc.items():
        c = value.get("ContainerBlueprint") if isinstance(value, dict) else None
        if path.startswith("/container/") and c and c.get("display_name"):
            out.append(_Tab(path.removeprefix("/container/"), c["display_name"]))
    return out


def _show_tab(client, container_id: str) -> None:
    """Bring container `container_id` to the front (the active tab of every Tabs container on the
    way to it), with the top and time panels hidden."""
    bp = client.get_blueprint()
    doc = dict(bp.blueprint)
    target = f"/container/{container_id}"
    changed = True
    while changed:  # walk up: the tab that holds the target, then the tab holding that one...
        changed = False
        for path, value in doc.items():
            c = value.get("ContainerBlueprint") if isinstance(value, dict) else None
            if not c:
                continue
            contents = c.get("contents") or []
            contents = [contents] if isinstance(contents, str) else contents
            if target in contents:
                if c.get("container_kind") == "Tabs" and c.get("active_tab") != target:
                    doc[path] = {**value, "ContainerBlueprint": {**c, "active_tab": target}}
                target, changed = path, True
                break
    viewport = dict(doc.get("/viewport", {}).get("ViewportBlueprint", {}))
    viewport.pop("maximized", None)
    doc["/viewport"] = {"ViewportBlueprint": viewport}
    _hide_panels(doc)
    client.set_blueprint(doc, store_id=bp.store_id)


def _hide_panels(doc: dict) -> None:
    doc["/top_panel"] = {"PanelBlueprint": {"state": "Hidden"}}
    time_panel = dict(doc.get("/time_panel", {}).get("TimePanelBlueprint", {}))
    time_panel["state"] = "Hidden"
    doc["/time_panel"] = {"TimePanelBlueprint": time_panel}
    for panel in ("/blueprint_panel", "/selection_panel"):
        doc[panel] = {"PanelBlueprint": {"state": "Hidden"}}


def _maximise(client, view_id: str) -> None:
    """Show only `view_id`, filling the window: maximised, top and time panels hidden."""
    bp = client.get_blueprint()
    doc = dict(bp.blueprint)
    viewport = dict(doc.get("/viewport", {}).get("ViewportBlueprint", {}))
    viewport["maximized"] = view_id
    doc["/viewport"] = {"ViewportBlueprint": viewport}
    _hide_panels(doc)
    client.set_blueprint(doc, store_id=bp.store_id)


def _fail(proc, log, what: str) -> SnapshotError:
    log.seek(0)
    text = log.read().decode(errors="replace")
    # every start-up mentions Vulkan; only a missing adapter means the driver is the cause
    no_adapter = re.search(r"no suitable (graphics )?adapter|failed to (create|find|request) .*adapter", text, re.IGNORECASE)
    hint = f"; {VULKAN_HINT}" if no_adapter else ""
    last = [ln for ln in text.splitlines() if "ERROR" in ln or "panic" in ln.lower()]
    detail = f": {last[-1].strip()[-200:]}" if last else ""
    return SnapshotError(f"the headless viewer {what}{detail}{hint}")


def _connect(ViewerClient, port: int, proc, deadline: float, log):
    while True:
        if proc.poll() is not None:
            raise _fail(proc, log, f"exited with code {proc.returncode} while starting")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.3).close()
            return ViewerClient(f"rerun+http://127.0.0.1:{port}/proxy")
        except OSError:
            pass
        if time.monotonic() > deadline:
            raise _fail(proc, log, "did not start in time")
        time.sleep(0.1)


def _wait_recording(client, proc, deadline: float, log):
    while True:
        state = client.get_state()
        if state.recordings:
            return state
        if proc.poll() is not None:
            raise _fail(proc, log, f"exited with code {proc.returncode}")
        if time.monotonic() > deadline:
            raise _fail(proc, log, "did not load the recording in time")
        time.sleep(0.2)


def _set_time(client, state, timeline: str | None, time_s: float | None) -> None:
    rec = next((r for r in state.recordings if r.store_id == state.active_recording), state.recordings[0])
    lines = {tl.name: tl for tl in rec.timelines}
    if timeline is None:  # the timeline Play uses, so the picture is what a viewer shows first
        timeline = "strobe" if "strobe" in lines else "t"
    if timeline not in lines:
        raise ParameterError(f"timeline {timeline!r} is not in the recording; it has {', '.join(lines)}")
    tl = lines[timeline]
    if tl.time_type == "duration":
        end_s = tl.end / 1e9
        value = end_s if time_s is None else float(time_s)
        if not (tl.start / 1e9 <= value <= end_s):
            raise ParameterError(f"--time {value:g} is not allowed: the recording spans t = "
                                 f"{tl.start / 1e9:g} ... {end_s:g} s")
        client.set_time(timeline, duration=value, play_state="paused")
    else:
        value = tl.end if time_s is None else int(time_s)
        if not (tl.start <= value <= tl.end):
            raise ParameterError(f"--time {value} is not allowed: {timeline} spans {tl.start} ... {tl.end}")
        client.set_time(timeline, sequence=value, play_state="paused")


def _stable_png(client, proc, deadline: float, log, view_id, max_size, repeats: int = 3,
                min_wait: float = 2.0) -> bytes:
    """Screenshots of the whole window until `repeats` in a row are identical (the lazily
    fetched data has all arrived), then the one asked for (a view, or the window)."""
    start = time.monotonic()
    previous, same = None, 0
    while True:
        if proc.poll() is not None:
            raise _fail(proc, log, f"exited with code {proc.returncode} while rendering")
        png = client.take_screenshot(None, max_size=max_size)
        digest = hashlib.sha256(png).digest()
        same = same + 1 if digest == previous else 1
        previous = digest
        if (same >= repeats and time.monotonic() - start >= min_wait) or time.monotonic() > deadline:
            break  # past the deadline it may still be changing (e.g. playing): take what there is
        time.sleep(0.5)
    return png if view_id is None else client.take_screenshot(view_id, max_size=max_size)
