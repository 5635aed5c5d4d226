"""`compare` of recordings: the runs and their slow-flow envelopes handed to the core comparison.

The analysis is `gyroviz.core.comparison`; this module only reads what a `Recording` holds.
"""

from __future__ import annotations

from collections.abc import Sequence

from gyroviz.core.comparison import Comparison, compare_runs, parameter_diff

__all__ = ["Comparison", "compare", "parameter_diff", "slow_flow_of"]


def slow_flow_of(recording):
    """The recorded envelope if it is a slow flow (it has the phases psi1, psi2), else None: a
    recorded harmonic fit is recomputed from the samples by the comparison itself."""
    env = recording.envelope
    return env if env is not None and hasattr(env, "psi1") else None


def compare(*recordings, labels: Sequence[str] | None = None) -> Comparison:
    """Compare recordings 2, 3, ... with the first (`Recording` objects, or anything with
    ``.run`` and ``.envelope``). See `gyroviz.core.comparison`."""
    return compare_runs([r.run for r in recordings], [slow_flow_of(r) for r in recordings], labels=labels)
