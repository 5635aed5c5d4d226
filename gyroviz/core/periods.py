"""Samples cut into drive periods: the blocks behind every per-period envelope and fit."""

from __future__ import annotations

import numpy as np


def whole_periods(n_samples: int, samples_per_period: int) -> int:
    """The number of whole drive periods in `n_samples` samples of simulate's grid
    tau_k = k T / samples_per_period, whose last sample closes the last period."""
    return max((n_samples - 1) // samples_per_period, 0)


def by_period(x: np.ndarray, samples_per_period: int, periods: int | None = None) -> np.ndarray:
    """The first `periods` periods of `x` as rows of `samples_per_period` samples (a view).

    `periods` defaults to as many whole blocks as `x` holds (``len(x) // samples_per_period``);
    pass `whole_periods` for a run on simulate's grid, whose extra closing sample belongs to
    no block.
    """
    m = len(x) // samples_per_period if periods is None else periods
    return np.asarray(x)[: m * samples_per_period].reshape(m, samples_per_period)
