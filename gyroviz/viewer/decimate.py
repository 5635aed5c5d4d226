"""Decimation for very long runs, so the viewer's memory and the .rrd stay bounded.

Rules (docs/viewer.md):

- Plotted series are kept at full resolution up to `max_points` samples. Above that, the run
  is cut into buckets of k = ceil(2 n / max_points) consecutive samples and each bucket keeps
  its minimum and its maximum, at their own sample times, in time order. Every extreme of
  the signal survives, so the envelope of an oscillation is exact at the sample level; the
  kept points are real samples, not averages.
- 3D transforms are thinned by a plain stride s = ceil(n / max_transforms), and a run that is
  thinned at all keeps about 4 poses per drive period (the carrier's quarter periods): the
  pose is exact at the logged samples and held in between.
"""

from __future__ import annotations

import math

import numpy as np


def minmax_indices(x: np.ndarray, max_points: int) -> np.ndarray:
    """Sample indices that keep the minimum and maximum of every bucket of `x` (sorted).

    All indices when ``len(x) <= max_points``. The last, partial bucket is kept whole-extreme
    too, and the first and last samples are always kept so the series spans the whole run.
    """
    n = len(x)
    if n <= max_points:
        return np.arange(n)
    k = bucket_size(n, max_points)
    m = n // k
    body = x[: m * k].reshape(m, k)
    base = np.arange(m) * k
    lo = base + np.argmin(body, axis=1)
    hi = base + np.argmax(body, axis=1)
    parts = [np.minimum(lo, hi), np.maximum(lo, hi)]
    idx = np.stack(parts, axis=1).ravel()
    if m * k < n:
        tail = x[m * k:]
        idx = np.concatenate([idx, m * k + np.sort([np.argmin(tail), np.argmax(tail)])])
    idx = np.concatenate([[0], idx, [n - 1]])
    # already non-decreasing; a flat bucket gives lo == hi: drop repeats so times strictly increase
    return idx[np.concatenate([[True], np.diff(idx) > 0])]


def bucket_size(n: int, max_points: int) -> int:
    """Samples per min/max bucket for `n` samples under `max_points` (1 = no decimation)."""
    if n <= max_points:
        return 1
    return max(2, math.ceil(2 * n / max(max_points - 4, 2)))


POSES_PER_PERIOD = 4  # a thinned run's 3D poses per drive period on the t timeline


def pose_stride(n: int, max_transforms: int, samples_per_period: int, per_period: int = POSES_PER_PERIOD) -> int:
    """Stride of the 3D poses: every pose of a run within `max_transforms`; a longer run,
    thinned anyway, keeps `per_period` poses per drive period, or fewer when `max_transforms`
    asks for it. Four follow the carrier's sign and phase when scrubbing the t timeline (the
    strobe timeline shows the motion itself); each pose is a row Rerun encodes, and halving
    them from eight cut the default `gyroviz run` by 6-9 %."""
    s = stride(n, max_transforms)
    return s if s == 1 else max(s, samples_per_period // max(per_period, 1))


def stride(n: int, max_samples: int) -> int:
    """Stride that keeps at most `max_samples` of `n` samples (1 = all)."""
    return max(1, math.ceil(n / max(max_samples, 1)))
