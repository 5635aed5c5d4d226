"""Reading a TOML file with one clear error line: the leaf that config and geometry share."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from gyroviz.errors import ParameterError


def read_toml(path: str | Path, kind: str = "config file") -> dict[str, Any]:
    """The tables of a TOML file, or one ParameterError line naming the file and the fault."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"{kind} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{kind} {str(path)!r} cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{kind} {str(path)!r} is not valid TOML: {exc}") from None
