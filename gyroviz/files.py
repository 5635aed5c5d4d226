"""Files that appear whole or not at all: `replacing` for outputs that may be rewritten,
`publish` for recordings, which are never overwritten."""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from gyroviz.errors import RecordingError


class NotARegularFile(OSError):
    """`open_regular` found a FIFO, a device or a directory; `kind` says which."""

    def __init__(self, kind: str):
        super().__init__(kind)
        self.kind = kind


def open_regular(path: str | Path) -> int:
    """A descriptor of `path` for blocking reads, only if it is a regular file.

    Opened with O_NONBLOCK, so that a FIFO with no writer cannot hang the open, and checked
    before anything is read (a device such as /dev/zero would read without end).

    Raises
    ------
    NotARegularFile
        With `kind` "a directory", "a FIFO", "a device" or "not a regular file".
    OSError
        From the open itself (FileNotFoundError, PermissionError, ...).
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise NotARegularFile("a directory" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                              else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file")
    os.set_blocking(fd, True)
    return fd


@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """Yield `PATH.part` to write; it becomes `path` when the block ends, and is removed if it fails.

    A reader never sees a half-written file under the final name.
    """
    path = Path(path)
    part = path.with_name(path.name + ".part")
    try:
        yield part
        os.replace(part, path)
    except BaseException:
        part.unlink(missing_ok=True)
        raise


def publish(part: str | Path, final: str | Path) -> None:
    """Move a closed, fsynced `part` to `final`, refusing to replace an existing file.

    A hard link fails atomically if the target exists; filesystems without hard links get
    a check followed by `os.replace`. The directory is fsynced, so the name survives a crash.

    Raises
    ------
    RecordingError
        `final` exists (`part` is kept, whole), or the move failed.
    """
    part, final = Path(part), Path(final)
    exists = f"{str(final)!r} already exists and is never overwritten; the data is kept in {str(part)!r}"
    try:
        os.link(part, final)
        os.unlink(part)
    except FileExistsError:
        raise RecordingError(exists) from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV, errno.EMLINK, errno.EACCES):
            raise RecordingError(f"cannot rename {str(part)!r} to {str(final)!r}: {exc.strerror}") from None
        if final.exists():
            raise RecordingError(exists) from None
        os.replace(part, final)
    _fsync_dir(final.parent)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
