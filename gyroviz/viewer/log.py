"""`log_run`: one Run (and its envelope and response branches) into Rerun, in bulk.

`log_run` calls one logger per entity family: the 3D motion (`gyroviz.viewer.motion`), the time series
(`gyroviz.viewer.plots`: angles, envelopes, energies, rates, residuals, analytic error), the
frequency response (`gyroviz.viewer.response`) and the summary (`gyroviz.viewer.summary`).
Analysis comes from `gyroviz.core` (beat period, residuals); the loggers only draw it.
Every per-sample quantity goes through `rr.send_columns`, in chunks of at most 16,384 rows
(`gyroviz.viewer.chunks.send_rows`), never a per-sample `rr.log` loop; the static parts
(meshes, axes, styles, summary) are logged once.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from gyroviz.errors import ParameterError
from gyroviz.viewer import entities as E
from gyroviz.viewer import plots
from gyroviz.viewer.decimate import bucket_size, stride
from gyroviz.viewer.motion import (  # noqa: F401 (re-exported: the CLI and compare use them from here)
    MAX_TRANSFORMS,
    TIMELINE_STROBE,
    Motion,
    auto_exaggeration,
    auto_factors,
    log_motion,
    nice_factor,
    parse_factor,
    scene_size,
    time_columns,
)
from gyroviz.viewer.plots import Scales, choose_scales

MAX_POINTS = 200_000       # per plotted series, before min/max decimation (125 per pixel at 1600 px)


@dataclass(frozen=True)
class LogInfo:
    """What `log_run` wrote.

    Attributes
    ----------
    exaggerate, exaggerate_turn : float
        Factors applied to phi, theta and to Omega_z t in the 3D view (1 = true scale).
    transform_stride : int
        Every `transform_stride`-th sample's pose was logged (1 = all).
    bucket : int
        Samples per min/max bucket of the plotted series (1 = full resolution).
    points : dict
        Logged sample count per entity path (without prefix).
    elapsed_s : float
        Wall time of the logging.
    mesh_source : str
        Where the meshes came from.
    size : float
        Largest extent of the device in scene units (mm), to place a camera.
    scales : gyroviz.viewer.plots.Scales
        The unit and y range of every time-series panel (for the blueprint).
    analytic : bool
        The error of the analytic solution was logged (its panel exists).
    residuals : bool
        The residuals of (30)-(31) were logged.
    motion : gyroviz.viewer.motion.Motion
        The 3D drawing (factors, gap, strobe).
    """

    exaggerate: float
    exaggerate_turn: float
    transform_stride: int
    bucket: int
    points: dict = field(default_factory=dict)
    elapsed_s: float = 0.0
    mesh_source: str = ""
    size: float = 1.4
    scales: Scales | None = None
    analytic: bool = False
    residuals: bool = False
    motion: Motion | None = None

    @property
    def decimation(self) -> str:
        """One sentence saying what was decimated."""
        return decimation(self.transform_stride, self.bucket)


def decimation(transform_stride: int, bucket: int) -> str:
    """One sentence saying what a pose stride and a min/max bucket size decimate."""
    pose = "every pose" if transform_stride == 1 else f"1 pose in {transform_stride}"
    series = ("plotted series at full resolution" if bucket == 1 else
              f"plotted series as min/max of every {bucket} samples (envelope exact)")
    return f"3D: {pose}; {series}"


def log_run(run, envelope=None, branches=None, *, exaggerate="auto", exaggerate_turn="auto", analytic: bool = False,
            recording=None, prefix: str = "/", max_points: int = MAX_POINTS,
            max_transforms: int = MAX_TRANSFORMS, name: str | None = None, notes=(), scene: bool = True,
            steady=None, styles=None, scales: Scales | None = None, check=None, beat=None) -> LogInfo:
    """Log a run into a Rerun recording: 3D motion, time series, envelopes, response, summary.

    Parameters
    ----------
    run : gyroviz.Run
        The simulated (or replayed) trajectory.
    envelope : gyroviz.core.slowflow.Envelope, optional
        Slow-flow envelope drawn as +-a1, +-a2 over phi and theta. Without it the run's own
        per-period harmonic envelope is drawn instead.
    branches : Branches, optional
        Frequency-response branches (`gyroviz.core.response.frequency_response`).
    exaggerate : float or "auto"
        Factor on phi and theta in the 3D view only (1 = true scale). "auto": a 1-2-5 value
        that puts the peak angle near 0.35 rad.
    exaggerate_turn : float or "auto"
        Factor on the substrate turn Omega_z t in the 3D view; "auto": 1 if the run turns
        a quarter turn or more, else enough to turn about that far.
    analytic : bool
        Also draw the error of the analytic solution (30)-(31) against the run (needs the
        envelope): its per-period maximum, in its own panel.
    recording : rerun.RecordingStream, optional
        Where to log (default: the global recording).
    prefix : str
        Entity-path prefix, e.g. "/runs/A" and "/runs/B" to put two runs in one recording.
    max_points, max_transforms : int
        Decimation budgets (see `gyroviz.viewer.decimate`).
    name : str, optional
        Title of the summary panel.
    notes : sequence of str
        Extra lines for the summary (e.g. the MCAP path).
    scene : bool
        Log the static scene (meshes, axes, labels); off for a second run in the same space.
    steady : SteadyState or callable, optional
        ``run.steady_state(...)`` if already computed (it is shown in the summary), or a
        function without arguments that returns it, called when the summary is written, last
        (e.g. waiting for a thread that computes it beside the logging).
    styles : mapping of str to (rgb, str), optional
        Series path -> colour and legend name, replacing the defaults: `compare` tells its
        runs apart so. Paths are the keys of `gyroviz.viewer.entities.SERIES`, `ERRORS` and
        `ENVELOPES` (every series, energy part, residual and envelope); for an envelope the
        name goes in brackets after "±a₁".
    scales : gyroviz.viewer.plots.Scales, optional
        Panel units and ranges; default `choose_scales` of this run. Runs shown in the same
        plots must share one (`choose_scales([run_a, run_b, ...])`).
    check : gyroviz.core.residual.PeriodCheck, optional
        The residuals and errors of (30)-(31) over drive periods; computed from `envelope`
        (`period_check`) when not given.
    beat : gyroviz.core.beat.Beat or callable, optional
        The beat period for the summary; measured from the run (`run_beat`) when not given;
        a function is called as for `steady`.

    Returns
    -------
    LogInfo
    """
    import rerun as rr

    from gyroviz.core.beat import run_beat
    from gyroviz.core.residual import period_check

    t_start = time.perf_counter()
    rec = recording
    P = lambda path: E.join(prefix, path)  # noqa: E731
    params = run.params
    n = len(run)
    if n < 2:
        raise ParameterError(f"run with {n} samples is not allowed: at least 2 are needed to draw it")
    styles = _check_styles(styles)
    t = run.tau / params.omega1
    motion = log_motion(rr, rec, P, run, exaggerate=exaggerate, exaggerate_turn=exaggerate_turn,
                        max_transforms=max_transforms, scene=scene)
    k, kt, s, colors, mesh_source, size = (motion.exaggerate, motion.exaggerate_turn, motion.transform_stride,
                                           motion.colors, motion.mesh_source, motion.size)
    points: dict[str, int] = dict(motion.points)

    if check is None and envelope is not None:
        check = period_check(run, envelope, budget=max(max_points // 8, 2))
    if scales is None:
        scales = choose_scales([run], [envelope], [check])
    out = plots.SeriesLog(rr, rec, prefix, t, styles, points)
    plots.log_angles(out, run, scales.angle, colors, max_points)
    env_tau, env_a1, env_a2, env_label = _envelope(run, envelope)
    env_index = plots.log_envelopes(out, env_tau, env_a1, env_a2, env_label, scales.angle, params,
                                    run.samples_per_period, max_points)
    plots.log_energies(out, run, scales.energy, colors, max_points)
    plots.log_rates(out, run, scales.rates, colors, max_points)
    if check is not None:
        plots.log_residuals(out, check, colors)
        if analytic:
            plots.log_errors(out, check, scales.error, colors)

    if branches is not None:
        from gyroviz.viewer.response import log_response

        es = stride(len(env_tau), max_points)
        log_response(rr, rec, P(E.RESPONSE), branches, sigma_run=params.sigma, colors=colors,
                     env_t=env_index, env_a1=np.asarray(env_a1)[::es], env_a2=np.asarray(env_a2)[::es])
        points[E.RESPONSE] = len(np.asarray(branches.sigma))

    from gyroviz.viewer.summary import markdown

    steady = run.end_state() if steady is None else steady() if callable(steady) else steady
    beat = beat() if callable(beat) else beat
    info = LogInfo(k, kt, s, bucket_size(n, max_points), points, 0.0, mesh_source, size, scales,
                   analytic and check is not None, check is not None)
    text = markdown(run, beat_info=run_beat(run) if beat is None else beat, steady=steady, slow=envelope,
                    exaggerate=k, exaggerate_turn=kt, decimation=info.decimation, name=name,
                    notes=[*notes, *motion.notes, f"meshes: {mesh_source}"])
    rr.log(P(E.SUMMARY), rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True, recording=rec)
    return dataclasses.replace(info, elapsed_s=time.perf_counter() - t_start, motion=motion)


def _check_styles(styles) -> dict:
    styles = dict(styles or {})
    known = [*E.SERIES, *E.ERRORS, *E.ENVELOPES]
    unknown = sorted(set(styles) - set(known))
    if unknown:
        raise ParameterError(f"styles for {', '.join(unknown)} are not allowed: the series are {', '.join(known)}")
    return styles


def _envelope(run, envelope):
    """(tau, a1, a2, label) drawn over the angles: the slow flow, else the run's harmonic fit."""
    if envelope is not None:
        return envelope.tau, envelope.a1, envelope.a2, "slow flow"
    h = run.envelope()
    return h.tau, h.a1, h.a2, "harmonic fit of the run"
