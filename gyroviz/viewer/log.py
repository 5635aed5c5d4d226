"""`log_run`: one Run (and its envelope and response branches) into Rerun, in bulk.

Every per-sample quantity goes through `rr.send_columns` (one call per entity), never a
per-sample `rr.log` loop; the static parts (meshes, axes, styles, summary) are logged once.
The entity tree is in `gyroviz.viewer.entities`, the decimation rule in
`gyroviz.viewer.decimate`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from gyroviz.errors import ParameterError
from gyroviz.viewer import entities as E
from gyroviz.viewer.decimate import bucket_size, minmax_indices, stride
from gyroviz.viewer.motion import (  # noqa: F401
    MAX_TRANSFORMS,
    TIMELINE_STROBE,
    auto_exaggeration,
    auto_factors,
    log_motion,
    nice_factor,
    parse_factor,
    scene_size,
    time_columns,
)

MAX_POINTS = 400_000       # per plotted series, before min/max decimation
ENVELOPE_COLOR = (255, 255, 255)  # over the blue and orange bands, and thick: the paper's Fig. 3 line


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
    """

    exaggerate: float
    exaggerate_turn: float
    transform_stride: int
    bucket: int
    points: dict = field(default_factory=dict)
    elapsed_s: float = 0.0
    mesh_source: str = ""
    size: float = 1.4
    motion: object = None  # gyroviz.viewer.motion.Motion: the 3D drawing (factors, gap, strobe)

    @property
    def decimation(self) -> str:
        """One sentence saying what was decimated."""
        pose = "every pose" if self.transform_stride == 1 else f"1 pose in {self.transform_stride}"
        series = ("plotted series at full resolution" if self.bucket == 1 else
                  f"plotted series as min/max of every {self.bucket} samples (envelope exact)")
        return f"3D: {pose}; {series}"


def _rgb(c, scale: float = 1.0, alpha: int | None = None):
    out = tuple(int(min(255, max(0, round(v * scale)))) for v in c[:3])
    return out + ((alpha,) if alpha is not None else ())


def log_run(run, envelope=None, branches=None, *, exaggerate="auto", exaggerate_turn="auto", analytic: bool = False,
            recording=None, prefix: str = "/", max_points: int = MAX_POINTS,
            max_transforms: int = MAX_TRANSFORMS, name: str | None = None, notes=(), scene: bool = True,
            steady=None, styles=None) -> LogInfo:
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
        Also draw the analytic solution (30)-(31) over phi and theta (needs the envelope).
    recording : rerun.RecordingStream, optional
        Where to log (default: the global recording).
    prefix : str
        Entity-path prefix, e.g. "/a" and "/b" to put two runs in one recording.
    max_points, max_transforms : int
        Decimation budgets (see `gyroviz.viewer.decimate`).
    name : str, optional
        Title of the summary panel.
    notes : sequence of str
        Extra lines for the summary (e.g. the MCAP path).
    scene : bool
        Log the static scene (meshes, axes, labels); off for a second run in the same space.
    steady : SteadyState, optional
        ``run.steady_state(...)`` if already computed (it is shown in the summary).
    styles : mapping of str to (rgb, str), optional
        Series path -> colour and legend name, replacing the defaults: `compare` tells its
        two runs apart so. Paths are the keys of `gyroviz.viewer.entities.SERIES` and
        `ENVELOPES`; for an envelope the name goes in brackets after "+a1", "-a1".

    Returns
    -------
    LogInfo
    """
    import rerun as rr

    t_start = time.perf_counter()
    rec = recording
    P = lambda path: E.join(prefix, path)  # noqa: E731
    params = run.params
    n = len(run)
    if n < 2:
        raise ParameterError(f"run with {n} samples is not allowed: at least 2 are needed to draw it")
    t = run.tau / params.omega1
    dtau = params.drive_period / run.samples_per_period
    motion = log_motion(rr, rec, P, run, exaggerate=exaggerate, exaggerate_turn=exaggerate_turn,
                        max_transforms=max_transforms, scene=scene)
    k, kt, s, colors, mesh_source, size = (motion.exaggerate, motion.exaggerate_turn, motion.transform_stride,
                                           motion.colors, motion.mesh_source, motion.size)
    cd, cs = colors["gimbal"], colors["plate"]
    points: dict[str, int] = dict(motion.points)

    # plotted series: full resolution, or min/max per bucket ------------------------------------
    energy = run.energy
    series = {
        f"{E.PHI}/phi": (run.phi, cd, 1.2),
        f"{E.THETA}/theta": (run.theta, cs, 1.2),
        f"{E.RATES}/dphi": (run.dphi, cd, 1.0),
        f"{E.RATES}/dtheta": (run.dtheta, cs, 1.0),
        f"{E.ENERGY}/drive": (energy.kin_drive + energy.pot_drive, cd, 2.0),
        f"{E.ENERGY}/sense": (energy.kin_sense + energy.pot_sense, cs, 2.0),
        f"{E.ENERGY_PARTS}/kin_drive": (energy.kin_drive, _rgb(cd, 0.6), 1.0),
        f"{E.ENERGY_PARTS}/pot_drive": (energy.pot_drive, _rgb(cd, 1.4), 1.0),
        f"{E.ENERGY_PARTS}/kin_sense": (energy.kin_sense, _rgb(cs, 0.6), 1.0),
        f"{E.ENERGY_PARTS}/pot_sense": (energy.pot_sense, _rgb(cs, 1.4), 1.0),
    }
    # The analytic solution (30)-(31) costs ~2 us a sample: at full resolution only when the
    # overlay is asked for. Its residuals are shown as their per-drive-period max |Delta| on a
    # log scale (as the paper's Fig. 4 reads: how many orders below the motion), from every
    # k-th period evaluated whole.
    solution = _analytic(run, envelope, np.arange(n)) if (analytic and envelope is not None) else None
    if solution is not None:
        series[f"{E.PHI}/analytic"] = (solution.phi, (255, 255, 255, 150), 0.8)
        series[f"{E.THETA}/analytic"] = (solution.theta, (255, 255, 255, 150), 0.8)
    residual = _residual_envelope(run, envelope, solution, max(max_points // 8, 2)) if envelope is not None else None
    names = {**{p_: v[0] for p_, v in E.SERIES.items()}, **E.ANALYTIC}
    styles = dict(styles or {})
    unknown = sorted(set(styles) - set(E.SERIES) - set(E.ENVELOPES) - set(E.ANALYTIC))
    if unknown:
        raise ParameterError(f"styles for {', '.join(unknown)} are not allowed: the series are "
                             f"{', '.join([*E.SERIES, *E.ENVELOPES, *E.ANALYTIC])}")
    for path, (x, color, width) in series.items():
        color, label = styles.get(path, (color, names[path]))
        c = _rgb(color, alpha=color[3] if len(color) > 3 else None)
        rr.log(P(path), rr.SeriesLines(colors=c, widths=width, names=label, aggregation_policy="MinMax"),
               static=True, recording=rec)
        keep = minmax_indices(np.asarray(x), max_points)
        rr.send_columns(P(path), indexes=_index(rr, t, keep), columns=rr.Scalars.columns(scalars=x[keep]),
                        recording=rec)
        points[path] = len(keep)
    if residual is not None:
        at, logs = residual
        for (path, color), y in zip(((f"{E.RESIDUAL}/delta1", cd), (f"{E.RESIDUAL}/delta2", cs)), logs):
            ok = np.isfinite(y)  # from rest, Delta is exactly 0 at tau = 0
            rr.log(P(path), rr.SeriesLines(colors=_rgb(color), widths=1.5, names=names[path]), static=True,
                   recording=rec)
            rr.send_columns(P(path), indexes=_index(rr, t, at[ok]), columns=rr.Scalars.columns(scalars=y[ok]),
                            recording=rec)
            points[path] = int(ok.sum())

    # envelopes +-a over phi and theta: the slow flow, else the run's per-period harmonic fit
    if envelope is not None:
        env_tau, env_a1, env_a2, env_label = envelope.tau, envelope.a1, envelope.a2, "slow flow"
    else:
        h = run.envelope()
        env_tau, env_a1, env_a2, env_label = h.tau, h.a1, h.a2, "harmonic fit of the run"
    es = stride(len(env_tau), max_points)
    env_tau, env_a1, env_a2 = (np.asarray(v)[::es] for v in (env_tau, env_a1, env_a2))
    env_index = [rr.TimeColumn(E.TIMELINE_T, duration=env_tau / params.omega1),
                 rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=np.round(env_tau / dtau).astype(np.int64)),
                 rr.TimeColumn(TIMELINE_STROBE, duration=env_tau / params.omega1)]
    for (path, labels), a in zip(E.ENVELOPES.items(), (env_a1, env_a2)):
        color, label = styles.get(path, (ENVELOPE_COLOR, env_label))
        rr.log(P(path), rr.SeriesLines(colors=[_rgb(color)] * 2, widths=[3.5, 3.5],
                                       names=[f"{lab} ({label})" for lab in labels]), static=True, recording=rec)
        if len(a):
            rr.send_columns(P(path), indexes=env_index, columns=rr.Scalars.columns(scalars=np.column_stack([a, -a])),
                            recording=rec)
        points[path] = len(a)

    # frequency response ------------------------------------------------------------------------
    steady = run.end_state() if steady is None else steady
    if branches is not None:
        from gyroviz.viewer.response import log_response

        log_response(rr, rec, P(E.RESPONSE), branches, sigma_run=params.sigma, colors=colors,
                     env_t=env_index, env_a1=env_a1, env_a2=env_a2,
                     steady=None if steady is None else (steady.a1, steady.a2))
        points[E.RESPONSE] = len(np.asarray(branches.sigma))

    # summary -----------------------------------------------------------------------------------
    from gyroviz.viewer.summary import beat, markdown, peak_envelope

    info = LogInfo(k, kt, s, bucket_size(n, max_points), points, 0.0, mesh_source, size)
    text = markdown(run, beat_info=beat(*peak_envelope(run), params), steady=steady, slow=envelope,
                    exaggerate=k, exaggerate_turn=kt, decimation=info.decimation, name=name,
                    notes=[*notes, *motion.notes, f"meshes: {mesh_source}"])
    rr.log(P(E.SUMMARY), rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True, recording=rec)
    return dataclasses.replace(info, elapsed_s=time.perf_counter() - t_start, motion=motion)


def _residual_envelope(run, envelope, solution, budget: int):
    """(sample index at mid-period, (log10 max|Delta1|, log10 max|Delta2|)) over whole drive
    periods: every period when `solution` is the full-resolution one, else every k-th period,
    evaluated at all its samples, within about `budget` samples. None without a whole period."""
    spp = run.samples_per_period
    periods = (len(run) - 1) // spp
    if periods < 1:
        return None
    k = 1 if solution is not None else stride(periods * spp, budget)
    idx = (np.arange(0, periods, k) * spp)[:, None] + np.arange(spp)
    sol = solution if solution is not None else _analytic(run, envelope, idx.ravel())
    if sol is None:
        return None
    full = solution is not None
    with np.errstate(divide="ignore"):
        logs = tuple(np.log10(np.abs(d[idx] if full else d.reshape(idx.shape)).max(axis=1))
                     for d in sol.residuals())
    return idx[:, spp // 2], logs


def _index(rr, t: np.ndarray, idx: np.ndarray) -> list:
    """The timelines of the samples `idx`: t (physical seconds), sample and strobe."""
    return time_columns(rr, t, idx)


def _analytic(run, envelope, grid: np.ndarray):
    """`AnalyticSolution` of eqs. (30)-(31) at run.tau[grid]; None if the module is missing."""
    try:
        from gyroviz.core.analytic import analytic_solution
    except ImportError:
        return None
    return analytic_solution(envelope, tau=run.tau[grid])
