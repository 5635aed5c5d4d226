"""One viewer set-up for `gyroviz run`, `replay` and `compare`: analyse, log, send the layout.

`show_run` computes what the plots show from `gyroviz.core` (the residuals and the error of
the analytic solution over drive periods, the beat period), logs the run with `log_run` and
sends the layout built for exactly what was logged (units, y ranges, which panels exist).
`show_runs` does the same for several runs in one recording (`compare`): one set of units
and ranges for all, one exaggeration, each run under its own prefix and styles.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from gyroviz.viewer.blueprint import blueprint_for
from gyroviz.viewer.log import MAX_POINTS, MAX_TRANSFORMS, LogInfo, log_run


def show_run(sink, run, envelope=None, branches=None, *, exaggerate="auto", exaggerate_turn="auto",
             analytic: bool = False, name: str | None = None, notes: Sequence[str] = (),
             max_points: int = MAX_POINTS, max_transforms: int = MAX_TRANSFORMS, steady=None,
             beat=None) -> LogInfo:
    """Log `run` into `sink` (`gyroviz.viewer.open_sink`) and make its layout the active one.

    Parameters are those of `log_run`; `sink.rec` is the recording; `steady` and `beat` when
    the caller has them already (or functions that return them, as `log_run` takes them).
    Returns its `LogInfo`.
    """
    from gyroviz.core.beat import run_beat
    from gyroviz.core.residual import period_check

    check = period_check(run, envelope, budget=max(max_points // 8, 2)) if envelope is not None else None
    info = log_run(run, envelope, branches, exaggerate=exaggerate, exaggerate_turn=exaggerate_turn,
                   analytic=analytic, recording=sink.rec, max_points=max_points, max_transforms=max_transforms,
                   name=name, notes=notes, steady=steady, check=check,
                   beat=(lambda: run_beat(run)) if beat is None else beat)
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


@dataclass(frozen=True)
class Shown:
    """One run of `show_runs`: where it goes and how it is told apart.

    Attributes
    ----------
    prefix : str
        Entity-path prefix ("/runs/A").
    run : gyroviz.Run
    envelope : Envelope, optional
        Its slow flow (drawn over the angles; the residuals need it).
    styles : dict, optional
        Series path -> (rgb, legend name), as `log_run` takes them.
    name : str, optional
        Title of its summary.
    notes : sequence of str
        Extra summary lines.
    """

    prefix: str
    run: Any
    envelope: Any = None
    styles: dict | None = None
    name: str | None = None
    notes: Sequence[str] = field(default_factory=tuple)


def log_runs(rec, shown: Sequence[Shown], *, exaggerate="auto", analytic: bool = False):
    """Log several runs into the recording `rec` on one set of units and ranges and one 3D
    factor ("auto": the smallest automatic one, so the 3D views compare like with like).

    Returns
    -------
    (dict, Scales, list)
        The `LogInfo` of each run by prefix, the shared scales, and each run's residual check
        (None without an envelope).
    """
    from gyroviz.core.beat import run_beat
    from gyroviz.core.residual import period_check
    from gyroviz.viewer.log import auto_exaggeration
    from gyroviz.viewer.plots import choose_scales

    checks = [period_check(s.run, s.envelope, budget=MAX_POINTS // 8) if s.envelope is not None else None
              for s in shown]
    scales = choose_scales([s.run for s in shown], [s.envelope for s in shown], checks)
    k = exaggerate if exaggerate not in (None, "auto") else min(auto_exaggeration(s.run)[0] for s in shown)
    infos = {s.prefix: log_run(s.run, s.envelope, exaggerate=k, analytic=analytic, recording=rec,
                               prefix=s.prefix, name=s.name, notes=s.notes, styles=s.styles, scales=scales,
                               check=c, beat=run_beat(s.run))
             for s, c in zip(shown, checks)}
    return infos, scales, checks


def show_runs(sink, shown: Sequence[Shown], *, exaggerate="auto", analytic: bool = False,
              legend: str | None = "LeftTop", send: bool = True):
    """Log several runs into `sink` (`log_runs`) with the default layout; returns (infos, blueprint).

    The blueprint has one 3D view per run and plots overlaying them, legends in `legend`
    (None: off); it is sent unless `send` is False (e.g. to add views).
    """
    from gyroviz.viewer.blueprint import build_blueprint

    infos, scales, checks = log_runs(sink.rec, shown, exaggerate=exaggerate, analytic=analytic)
    first = next(iter(infos.values()))
    p = shown[0].run.params
    blueprint = build_blueprint(prefixes=[s.prefix for s in shown], exaggerate=first.exaggerate,
                                response_plot=False, residuals=all(c is not None for c in checks),
                                analytic=analytic and all(c is not None for c in checks), scales=scales,
                                size=first.size, drive_period_s=p.drive_period / p.omega1, legend=legend)
    if send:
        sink.send_blueprint(blueprint)
    return infos, blueprint
