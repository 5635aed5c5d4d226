"""A live recording is one whose writer holds an exclusive `flock` on it.

The writer of ``NAME.mcap.part`` (and of an ``.rrd.part`` saved by the viewer sink) takes the
lock right after creating the file and keeps it until the file is closed; the kernel drops
it when the process dies, however it dies. Readers test for it with a shared lock taken and
released at once, so `list`, `recover` and `clean` can leave a file that is still being
written alone. `flock` locks belong to an open file, not to a process, so the test works in
the writer's own process too. The writer's PID comes from ``/proc/locks`` (Linux); elsewhere
the file is still recognised as live, only without its PID.
"""

from __future__ import annotations

import os
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Windows
    fcntl = None

from gyroviz.errors import RecordingError


class LiveRecordingError(RecordingError):
    """The file is still being written by a running process."""

    def __init__(self, path: Path, pid: int | None):
        self.pid = pid
        super().__init__(f"{path}: is still being written by {describe(pid)}; it is left alone "
                         "(wait for that run to end, or stop it)")


def describe(pid: int | None) -> str:
    return f"PID {pid}" if pid else "another process"


def hold(fd: int) -> None:
    """Lock the open file `fd` exclusively for as long as it stays open (waits for a reader's
    instant test to pass)."""
    if fcntl is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:  # a filesystem without flock: the file is not marked live, nothing else changes
            pass


def writer_of(path: str | os.PathLike) -> int | None | bool:
    """The PID of the process writing `path` (``0`` if it cannot be found), or False if the
    file is not live (or cannot be opened)."""
    if fcntl is None:
        return False
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        st = os.fstat(fd)
        os.close(fd)
        return _pid_of(st) or 0
    except OSError:
        os.close(fd)
        return False
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)
    return False


def check_not_live(path: Path) -> None:
    """Raise `LiveRecordingError` if `path` is still being written."""
    pid = writer_of(path)
    if pid is not False:
        raise LiveRecordingError(path, pid or None)


def _pid_of(st: os.stat_result) -> int | None:
    """The PID holding a FLOCK write lock on the file of `st`, from /proc/locks."""
    want = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    try:
        text = Path("/proc/locks").read_text()
    except OSError:
        return None
    for line in text.splitlines():
        parts = line.split()
        if "->" in parts:  # a waiter, not the holder
            continue
        if len(parts) >= 6 and parts[1] == "FLOCK" and parts[3] == "WRITE" and parts[5] == want:
            try:
                return int(parts[4])
            except ValueError:
                return None
    return None
