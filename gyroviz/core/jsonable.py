"""Values that JSON can carry, for the command line's --json, the recordings' config and the
result objects' `to_dict`: one conversion, with a choice of what nan and inf become."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np


def jsonable(value: Any, *, nonfinite: Literal["null", "repr"] = "null") -> Any:
    """`value` as dicts, lists, str, int, float, bool and None.

    Mappings get string keys, tuples and arrays become lists, numpy scalars Python ones; nan
    and inf become null (``nonfinite="null"``) or their repr, ``'nan'``, ``'inf'``
    (``"repr"``: kept apart from a missing value); anything else becomes its `str`.
    """
    if isinstance(value, Mapping):
        return {str(k): jsonable(v, nonfinite=nonfinite) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [jsonable(v, nonfinite=nonfinite) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None if nonfinite == "null" else repr(value)
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)
