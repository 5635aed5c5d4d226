"""Short reprs for result objects that hold long arrays: shapes and ranges, never the data."""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np


def _field(value: Any) -> str:
    if isinstance(value, np.ndarray):
        if value.size == 0:
            return f"array({value.shape})"
        if value.dtype == bool:
            return f"{int(value.sum())}/{value.size} True"
        if np.issubdtype(value.dtype, np.number) and value.ndim == 1 and np.isrealobj(value):
            finite = value[np.isfinite(value)]
            if len(finite):
                return f"[{len(value)}: {finite.min():.4g} .. {finite.max():.4g}]"
        return f"array{value.shape}"
    if is_dataclass(value):
        return type(value).__name__ + "(...)"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)) and len(value) > 3:
        return f"[{len(value)} {type(value[0]).__name__}]"
    return repr(value)


def short_repr(obj: Any, names: tuple[str, ...] | None = None) -> str:
    """``Name(field=summary, ...)``: arrays as their length and range, nested results by type."""
    names = names or tuple(f.name for f in fields(obj))
    return f"{type(obj).__name__}(" + ", ".join(f"{n}={_field(getattr(obj, n))}" for n in names) + ")"
