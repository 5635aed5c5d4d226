"""Factors on the angles in a drawing (3D view, movie): chosen so the motion can be seen.

A drawing exaggerates phi and theta by K, and the substrate's turn Omega_z t by K_turn; the
plotted numbers never are. The automatic K aims the peak angle near `TARGET_ANGLE`, and the
automatic K_turn turns a short run's substrate about a quarter turn, both as 1-2-5 values.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gyroviz.errors import ParameterError

TARGET_ANGLE = 0.35        # rad: the automatic exaggeration aims the peak angle at about 20 degrees
TARGET_TURN = math.pi / 2  # rad: ... and the substrate's total turn at a quarter turn or more


def nice_factor(raw: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above `raw`, and at least 1."""
    if not math.isfinite(raw) or raw <= 1:
        return 1.0
    mag = 10.0 ** math.floor(math.log10(raw))
    return max(m * mag for m in (1, 2, 5) if m * mag <= raw * (1 + 1e-12))


def auto_factors(peak: float, turn: float) -> tuple[float, float]:
    """Default factors for a peak |phi|, |theta| and a total substrate turn |Omega_z| tau (rad):
    the peak angle near 0.35 rad, the turn at least pi/2 (1-2-5 values, never below 1)."""
    return (nice_factor(TARGET_ANGLE / peak) if peak > 0 else 1.0,
            nice_factor(TARGET_TURN / turn) if turn > 0 else 1.0)


def auto_exaggeration(run: Any) -> tuple[float, float]:
    """`auto_factors` of a run."""
    peak = float(max(np.max(np.abs(run.phi)), np.max(np.abs(run.theta))))
    return auto_factors(peak, abs(run.params.omega_z) * float(run.tau[-1]))


def parse_factor(value: Any, default: float, what: str) -> float:
    """An exaggeration option: 'auto' (or None) gives `default`, else a number > 0."""
    if value is None or value == "auto":
        return default
    try:
        k = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{what}={value!r} is not allowed: a number > 0 or 'auto'") from None
    if not (math.isfinite(k) and k > 0):
        raise ParameterError(f"{what}={value!r} is not allowed: a number > 0 (1 = true scale) or 'auto'")
    return k
