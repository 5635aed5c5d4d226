"""Headless screenshots of the real Rerun viewer, for slides and tests.

A headless ``rerun`` process (no window; on a machine without GPU it renders with Mesa's
software Vulkan, package ``mesa-vulkan-drivers``) opens the .rrd; the time cursor is put
at `time`, and screenshots are taken until two in a row are identical: the viewer fetches
chunks lazily, so the first frames of a large file are still filling in.
"""

from __future__ import annotations

import hashlib
import os
import re
import socket
import subprocess
import tempfile
import time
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


def snapshot(rrd: str | Path, out: str | Path, *, time_s: float | None = None, timeline: str = "t",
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
        Time cursor on `timeline` (seconds for the duration timeline ``t``, an index for
        ``sample``); default the end of the recording.
    size : (int, int)
        Window size in points (the PNG may have twice the pixels on a HiDPI setting).
    view : str, optional
        Name of one view to capture instead of the whole window (e.g. "device 3D ...").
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
    SnapshotError
        No Vulkan driver, or the viewer failed or timed out.
    """
    from rerun.experimental import ViewerClient

    from gyroviz.viewer.sink import rerun_executable, stop_process

    rrd, out = Path(rrd), Path(out)
    if not rrd.is_file():
        raise ParameterError(f"{str(rrd)!r} is not a file; give a saved .rrd recording")
    with open(rrd, "rb") as f:
        if f.read(3) != b"RRF":  # the viewer would only say so in its log, after the timeout
            raise ParameterError(f"{str(rrd)!r} is not a Rerun .rrd file (no RRF header)")
    ok, where = vulkan_available()
    if not ok:
        raise SnapshotError(f"no Vulkan driver found ({where}); {VULKAN_HINT}")
    port = _free_port()
    cmd = [rerun_executable(), "--headless", "--port", str(port), "--window-size", f"{size[0]}x{size[1]}",
           "--hide-welcome-screen", "--memory-limit", "75%"]
    log = tempfile.TemporaryFile()  # noqa: SIM115  (closed with the process below, read on failure)
    env = {**os.environ, "NO_COLOR": "1", "RUST_LOG_STYLE": "never"}  # plain text for error lines
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=log, start_new_session=True, env=env)
    deadline = time.monotonic() + timeout
    try:
        client = _connect(ViewerClient, port, proc, deadline, log)
        client.open(str(rrd.resolve()))
        state = _wait_recording(client, proc, deadline, log)
        _set_time(client, state, timeline, time_s)
        view_id = _view_id(state, view) if view else None
        png = _stable_png(client, proc, deadline, log, view_id, max_size)
    finally:
        stop_process(proc)
        log.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    with replacing(out) as part:
        part.write_bytes(png)
    return out


def _fail(proc, log, what: str) -> SnapshotError:
    log.seek(0)
    text = log.read().decode(errors="replace")
    # every start-up mentions Vulkan; only a missing adapter means the driver is the cause
    no_adapter = re.search(r"no suitable (graphics )?adapter|failed to (create|find|request) .*adapter", text, re.I)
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


def _set_time(client, state, timeline: str, time_s: float | None) -> None:
    rec = next((r for r in state.recordings if r.store_id == state.active_recording), state.recordings[0])
    lines = {tl.name: tl for tl in rec.timelines}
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


def _view_id(state, name: str) -> str:
    for v in state.views:
        if v.name == name or v.name.startswith(name):
            return v.view_id
    raise ParameterError(f"view {name!r} is not in the layout; views: {', '.join(v.name for v in state.views)}")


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
