"""The type tests behind every "is not allowed" of a number: one definition of a real and of
a whole number for the parameters, the solver settings, the geometry and the outputs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def is_number(value: Any) -> bool:
    """A real number: an int or float (numpy's too), not a bool; it may be nan or inf."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.integer, np.floating))


def is_real(value: Any) -> bool:
    """A finite real number: `is_number` and neither nan nor inf."""
    return is_number(value) and math.isfinite(value)


def is_whole(value: Any) -> bool:
    """An integer (numpy's too), not a bool."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, np.integer))
