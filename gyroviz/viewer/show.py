"""One viewer set-up for `gyroviz run`, `replay` and `compare`: analyse, log, send the layout.

`show_run` computes what the plots show from `gyroviz.core` (the residuals and the error of
the analytic solution over drive periods, the beat period), logs the run with `log_run` and
sends the layout built for exactly what was logged (units, y ranges, which panels exist).
"""

from __future__ import annotations

from collections.abc import Sequence

from gyroviz.viewer.blueprint import blueprint_for
from gyroviz.viewer.log import MAX_POINTS, MAX_TRANSFORMS, LogInfo, log_run


def show_run(sink, run, envelope=None, branches=None, *, exaggerate="auto", exaggerate_turn="auto",
             analytic: bool = False, name: str | None = None, notes: Sequence[str] = (),
             max_points: int = MAX_POINTS, max_transforms: int = MAX_TRANSFORMS, steady=None) -> LogInfo:
    """Log `run` into `sink` (`gyroviz.viewer.open_sink`) and make its layout the active one.

    Parameters are those of `log_run`; `sink.rec` is the recording. Returns its `LogInfo`.
    """
    from gyroviz.core.beat import run_beat
    from gyroviz.core.residual import period_check

    check = period_check(run, envelope, budget=max(max_points // 8, 2)) if envelope is not None else None
    info = log_run(run, envelope, branches, exaggerate=exaggerate, exaggerate_turn=exaggerate_turn,
                   analytic=analytic, recording=sink.rec, max_points=max_points, max_transforms=max_transforms,
                   name=name, notes=notes, steady=steady, check=check, beat=run_beat(run))
    sink.send_blueprint(blueprint_for(info, run.params, response_plot=branches is not None))
    return info


def recorded_exaggeration(metadata: dict, requested="auto"):
    """The factor a replay uses: the one asked for, else the one the recording was made with."""
    if requested not in (None, "auto"):
        return requested
    value = metadata.get("exaggerate")
    if value is None:
        return "auto"
    try:
        k = float(value)
    except (TypeError, ValueError):
        return "auto"
    return k if k > 0 else "auto"
