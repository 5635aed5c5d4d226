"""Reading a TOML file with one clear error line: the leaf that config and geometry share."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from gyroviz.errors import ParameterError
from gyroviz.files import NotARegularFile, open_regular

MAX_BYTES = 1 << 20  # a parameter or geometry file is a few hundred bytes; more is a mistake


def read_toml(path: str | Path, kind: str = "config file") -> dict[str, Any]:
    """The tables of a TOML file, or one ParameterError line naming the file and the fault.

    Only a regular file of at most 1 MiB is read: a FIFO would block, a device such as
    /dev/zero would read without end, and deep nesting is refused instead of recursing.
    """
    path = Path(path)
    try:
        fd = open_regular(path)
    except FileNotFoundError:
        raise ParameterError(f"{kind} {str(path)!r} does not exist") from None
    except NotARegularFile as exc:
        raise ParameterError(f"{kind} {str(path)!r} is {exc.kind}: a regular TOML file is needed") from None
    except OSError as exc:
        raise ParameterError(f"{kind} {str(path)!r} cannot be read: {exc.strerror}") from None
    with os.fdopen(fd, "rb") as f:
        data = f.read(MAX_BYTES + 1)
    if len(data) > MAX_BYTES:
        raise ParameterError(f"{kind} {str(path)!r} is larger than {MAX_BYTES >> 20} MiB: not a parameter file")
    try:
        return tomllib.loads(data.decode())
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{kind} {str(path)!r} is not UTF-8 text: {exc.reason}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{kind} {str(path)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(f"{kind} {str(path)!r} nests too deeply to be a parameter file") from None
