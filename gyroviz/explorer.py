"""`explore()`: move a parameter, watch the gyroscope change, in a notebook with the Rerun viewer.

Every change of a control is answered twice:

1. a preview, at once: the slow flow, the frequency-response branches and, from them, the
   analytic solution (30)-(31) on a coarse grid, drawn like a run (3D motion, angles with
   their envelopes, energies, the response curve with its operating point, the summary);
2. the full model, integrated in the background, which replaces the preview when it is done.

One worker thread does both, so no two runs ever log into the view at the same time. Each
change raises a generation counter: a preview or a run of an older generation is dropped
before it is logged, and a full run still being integrated is stopped at its next block of
samples (its block callback raises). Each shown state is a recording of its own that the
viewer is switched to, so the plots never mix samples of two parameter sets.

The controls' bounds follow the parameter validation (damping >= 0, w > 0, sigma > -1, a run
length the integrator accepts), so a value the model refuses cannot be entered. A run that
fails (the motion escapes over the softening barrier, say) leaves the preview in view and
says why in the status line.
"""

from __future__ import annotations

import logging
import math
import tempfile
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from gyroviz.core.params import Params
from gyroviz.errors import GyrovizError, ParameterError
from gyroviz.presets import get_preset

LOG = logging.getLogger(__name__)
APP_ID = "gyroviz"
MODELS = ("cubic", "exact")
PREVIEW_POINTS = 4000            # points of each slow-flow series in a preview
MAX_POINTS = 20_000              # per plotted series: a browser viewer holds every state shown
MAX_TRANSFORMS = 20_000          # 3D poses per body
CONTROLS = ("sigma", "omega_z", "c1", "c2", "f0", "w")
SLIDER_STEPS = 400


class Superseded(Exception):
    """A newer control change came in: the work under way is dropped."""


@dataclass(frozen=True)
class Settings:
    """What the controls say: the parameters, the model and the run length.

    Attributes
    ----------
    params : Params
    model : {"cubic", "exact"}
    tau_end : float
        Run length in dimensionless time.
    """

    params: Params
    model: str = "cubic"
    tau_end: float = 4.0e5


@dataclass(frozen=True)
class Bound:
    """The range of one control: `lo` ... `hi` in steps of `step` (of log10 x if `log`); both
    ends are values the model accepts."""

    lo: float
    hi: float
    step: float
    log: bool = False


@dataclass
class Shown:
    """One state put into the view (or refused), for the status line, tests and benchmarks.

    Attributes
    ----------
    generation : int
        The control change it answers.
    kind : {"preview", "full", "error"}
    requested : float
        `time.perf_counter()` of the control change.
    done : float
        When it was in the view (logged and flushed), or when it failed.
    recording_id : str
        The Rerun recording it went into ("" for an error).
    message : str
        What the status line said.
    run : Run, optional
        The full run drawn.
    envelope : Envelope, optional
        Its slow flow.
    stage : {"preview", "full"}
        For an error: which of the two failed.
    """

    generation: int
    kind: str
    requested: float
    done: float
    recording_id: str = ""
    message: str = ""
    run: Any = None
    envelope: Any = None
    stage: str = "full"

    @property
    def latency_s(self) -> float:
        return self.done - self.requested


def control_bounds(params: Params, tau_end: float) -> dict[str, Bound]:
    """Slider ranges around `params` that stay inside what `Params` and `simulate` accept.

    The lower ends are those of the validation (c1, c2, f0 >= 0; w > 0; sigma > -1; a run of
    at least a few drive periods); the upper ends span a few times the given values, the
    scales on which the damping, the Coriolis splitting and the drive change the picture.
    """
    from gyroviz.core.detuning import detuning_window
    from gyroviz.core.simulate import MAX_SAMPLES

    scale = max(params.c1, params.c2, abs(params.omega_z), 1e-6)
    lo, hi = detuning_window(params, 0.0)
    half = max(abs(hi - params.sigma), abs(params.sigma - lo), 8 * scale)
    sigma_lo = max(params.sigma - half, -1.0 + 1e-6)  # p = 1 + sigma > 0
    c_hi = 5 * max(params.c1, params.c2, 1e-6)
    wz = max(abs(params.omega_z), 1e-6)
    # the drive on a log scale, from a hundredth to past the escape over the barrier; from 0 if
    # the preset has none (a free decay)
    f0 = Bound(params.f0 / 100, 1.0, math.log10(100 / params.f0) / SLIDER_STEPS, True) if params.f0 > 0 \
        else Bound(0.0, 1e-5, 1e-5 / SLIDER_STEPS)
    w_half = min(25 * scale, 0.5 * params.w)
    periods = 64 * params.drive_period  # shortest run: a few periods of every output grid
    # longest run: the integrator's sample cap at 32 samples per period, and 4x the preset
    tau_cap = min(4 * tau_end, (MAX_SAMPLES - 1) * params.drive_period / 32)

    def b(lo_: float, hi_: float) -> Bound:
        return Bound(lo_, hi_, (hi_ - lo_) / SLIDER_STEPS)

    return {"sigma": b(sigma_lo, params.sigma + half), "omega_z": b(-5 * wz, 5 * wz),
            "c1": b(0.0, c_hi), "c2": b(0.0, c_hi), "f0": f0,
            "w": b(params.w - w_half, params.w + w_half), "tau_end": b(periods, max(tau_cap, periods * 2))}


# the cheap part: slow flow, branches --------------------------------------------------------

@dataclass(frozen=True)
class Preview:
    """What a control change shows at once.

    Attributes
    ----------
    settings : Settings
    envelope : Envelope
        The slow flow on one point per drive period.
    branches : Branches or None
        The frequency response over the detuning window (None without a drive).
    notes : tuple of str
        What could not be computed.
    elapsed_s : float
    """

    settings: Settings
    envelope: Any
    branches: Any
    notes: tuple[str, ...] = ()
    elapsed_s: float = 0.0


def preview(settings: Settings) -> Preview:
    """The slow flow and the frequency response of `settings` (milliseconds to a few tenths).

    Raises
    ------
    SimulationError
        The slow flow itself runs away.
    """
    from gyroviz.core.slowflow import slow_flow

    t0 = time.perf_counter()
    p = settings.params
    envelope = slow_flow(p, tau=np.arange(0.0, settings.tau_end, p.drive_period))
    notes: list[str] = []
    branches = response_branches(p, envelope, notes)
    return Preview(settings, envelope, branches, tuple(notes), time.perf_counter() - t0)


def response_branches(params: Params, envelope, notes: list[str]):
    """The frequency response over the detuning window of `params` (None, with a note, if none)."""
    if not params.f0 > 0:
        notes.append("frequency response not shown: no drive (f0 = 0), the motion is a free decay")
        return None
    from gyroviz.core.detuning import detuning_window
    from gyroviz.core.response import frequency_response

    lo, hi = detuning_window(params, float(np.max(envelope.a1)))
    try:
        return frequency_response(params, np.linspace(lo, hi, 201))
    except GyrovizError as exc:
        notes.append(f"frequency response not shown: {exc}")
        return None


# the view ------------------------------------------------------------------------------------

COLORS = {"gimbal": (66, 135, 245), "plate": (245, 166, 35)}  # the 3D view's body colours, as log_run draws


def log_preview(rec, pv: Preview, *, name: str, notes=()) -> None:
    """The envelopes +-a1, +-a2, the mode energies they carry, the response curve with its
    operating point and a summary into `rec`, and the layout; the 3D view stays empty until
    the full run comes."""
    import rerun as rr

    from gyroviz.core.beat import measure_beat
    from gyroviz.viewer import entities as E
    from gyroviz.viewer import plots
    from gyroviz.viewer.blueprint import build_blueprint
    from gyroviz.viewer.decimate import stride

    env, p = pv.envelope, pv.settings.params
    peak = max(float(np.max(env.a1)), float(np.max(env.a2)), 1e-12)
    # the mode energies averaged over a drive period, to leading order in the amplitudes:
    # phi = a1 cos(p tau - Psi1) gives <T1 + V1> = (p^2 + 1) a1^2 / 4, and the sense mode
    # mu (p^2 + w^2) a2^2 / 4
    e_drive = 0.25 * (p.p**2 + 1.0) * env.a1**2
    e_sense = 0.25 * p.mu * (p.p**2 + p.w**2) * env.a2**2
    angle = plots.angle_scale(peak)
    glyphs = plots.label_glyphs(angle.range[1] / plots.PAD)
    energy = plots.positive_scale(max(float(np.max(e_drive)), float(np.max(e_sense))), glyphs, "I₀ω₁²")
    scales = plots.Scales(angle, plots.Scale(angle.factor, f"{angle.unit} per unit τ", angle.range), energy)
    out = plots.SeriesLog(rr, rec, "/", env.tau / p.omega1, {}, {})
    # the envelopes change on the damping time, thousands of drive periods: a few thousand
    # points draw them, and every state shown stays in the browser's memory
    es = stride(len(env.tau), PREVIEW_POINTS)
    index = plots.log_envelopes(out, env.tau, env.a1, env.a2, "slow flow", scales.angle, p, 1, PREVIEW_POINTS)
    e_drive, e_sense, a1, a2 = e_drive[::es], e_sense[::es], env.a1[::es], env.a2[::es]
    for path, e, color in ((f"{E.ENERGY}/drive", e_drive, COLORS["gimbal"]),
                           (f"{E.ENERGY}/sense", e_sense, COLORS["plate"])):
        out.style(path, color, 2.0, f"{E.SERIES[path][0]} (slow flow, period average)", minmax=False)
        rr.send_columns(out.path(path), indexes=index, columns=rr.Scalars.columns(scalars=energy(e)), recording=rec)
    if pv.branches is not None:
        from gyroviz.viewer.response import log_response

        log_response(rr, rec, E.join("/", E.RESPONSE), pv.branches, sigma_run=p.sigma, colors=COLORS,
                     env_t=index, env_a1=a1, env_a2=a2)
    beat = measure_beat(env.tau, env.a1, env.a2, p)
    rr.log(E.join("/", E.SUMMARY), rr.TextDocument(preview_markdown(pv, beat, name, notes),
                                                  media_type=rr.MediaType.MARKDOWN), static=True, recording=rec)
    rec.send_blueprint(build_blueprint(response_plot=pv.branches is not None, residuals=False, scales=scales))


def preview_markdown(pv: Preview, beat, name: str, notes=()) -> str:
    """The summary of a preview: the slow flow's end state and peaks, the beat, the parameters."""
    from gyroviz.viewer.summary import SYMBOLS, seconds

    env, s = pv.envelope, pv.settings
    p = s.params
    L = [f"### {name}", "",
         (f"slow flow · τ 0 … {s.tau_end:.6g} · t 0 … {seconds(s.tau_end / p.omega1)} · computed in "
          f"{pv.elapsed_s * 1e3:.0f} ms"), "",
         "**Slow flow**", "",
         f"- at the end: a₁ = {env.a1[-1]:.4g} rad, a₂ = {env.a2[-1]:.4g} rad",
         f"- peaks: a₁ = {np.max(env.a1):.4g}, a₂ = {np.max(env.a2):.4g}",
         f"- beat predicted 2π/ω_z: {seconds(beat.predicted_s)}", ""]
    if pv.branches is not None:
        m = pv.branches.multivalued()
        L += [f"- response: {'multi-valued over σ ' + f'{m[0]:.3g} … {m[1]:.3g}' if m else 'single-valued'}", ""]
    L += ["**Parameters** (eq. 8)", "", "| | |", "|---|---|"]
    L += [f"| {SYMBOLS.get(k, k)} | {v:.6g} |" for k, v in p.to_dict().items()]
    L += ["", *[f"- {n}" for n in [*notes, *pv.notes]]]
    return "\n".join(L).rstrip() + "\n"


def log_state(rec, run, envelope, branches, *, name: str, notes=(), exaggerate="auto", exaggerate_turn="auto",
              max_points: int = MAX_POINTS, max_transforms: int = MAX_TRANSFORMS):
    """Log one full run into `rec` and send its layout; returns the `LogInfo`."""
    from gyroviz.viewer.blueprint import blueprint_for
    from gyroviz.viewer.log import log_run

    info = log_run(run, envelope, branches, exaggerate=exaggerate, exaggerate_turn=exaggerate_turn, recording=rec,
                   max_points=max_points, max_transforms=max_transforms, name=name, notes=notes)
    rec.send_blueprint(blueprint_for(info, run.params, response_plot=branches is not None))
    return info


class DesktopViewer:
    """The Rerun desktop viewer as the explorer's view, for a script or a notebook.

    Each state is a recording sent to the viewer over gRPC; the viewer is switched to it and
    all but the newest `keep` states are closed, so its memory holds a few runs, not all.

    Parameters
    ----------
    url : str, optional
        A running viewer's gRPC address ("rerun+http://127.0.0.1:9876/proxy"); default: spawn
        one on `port`.
    port : int
        Port of the spawned viewer.
    keep : int
        States left open in the viewer (>= 1).
    """

    def __init__(self, url: str | None = None, *, port: int = 9876, keep: int = 2) -> None:
        import rerun as rr
        from rerun.experimental import ViewerClient

        if isinstance(keep, bool) or not isinstance(keep, int) or keep < 1:
            raise ParameterError(f"keep={keep!r} is not allowed: an integer >= 1")
        if url is None:
            rr.spawn(port=port, connect=False, hide_welcome_screen=True)
            url = f"rerun+http://127.0.0.1:{port}/proxy"
        self.url, self.keep = url, keep
        self.client = ViewerClient(url)
        self._shown: list[str] = []

    def add_recording(self, rec) -> None:
        rec.connect_grpc(self.url)

    def set_active_recording(self, recording_id: str) -> None:
        try:
            self.client.set_location(f"about:recording?app_id={APP_ID}&recording_id={recording_id}")
            self._shown = [r for r in self._shown if r != recording_id] + [recording_id]
            old, self._shown = self._shown[:-self.keep], self._shown[-self.keep:]
            if old:
                open_ids = {r.store_id for r in self.client.get_state().recordings}
                close = [sid for sid in (f"Recording:{APP_ID}:{r}" for r in old) if sid in open_ids]
                if close:
                    self.client.close(store_ids=close)
        except (RuntimeError, OSError, ConnectionError) as exc:
            raise GyrovizError(f"the Rerun viewer at {self.url} does not answer ({exc}); is it still open?") from None


class Explorer:
    """Controls, a Rerun viewer and the worker that answers the controls.

    Parameters
    ----------
    preset : str
        The preset the controls start from (`gyroviz presets`).
    model : {"cubic", "exact"}
    tau_end : float, optional
        Run length; default the preset's.
    viewer : "notebook", "desktop" or an object, optional
        Where the states go. "notebook" (default): a `rerun.notebook.Viewer` (`width`,
        `height`) shown under the controls. "desktop": the Rerun desktop viewer, spawned
        (`DesktopViewer`), for a plain script too. Or anything with
        ``add_recording(recording)`` and ``set_active_recording(recording_id=...)``.
    out : path
        Folder of the MCAP recordings and snapshots the buttons make.
    samples_per_period : int
        Output grid of the full run.
    max_points, max_transforms : int
        Decimation budgets of each shown state.
    start : bool
        Answer the first state at once (else at the first `update`).
    changes : float
        Parameter values to start from instead of the preset's (``sigma=2e-5``).
    """

    def __init__(self, preset: str = "paper", *, model: str = "cubic", tau_end: float | None = None, viewer=None,
                 width: int | Literal["auto"] = "auto", height: int = 720, out: str | Path = "recordings",
                 samples_per_period: int = 16, max_points: int = MAX_POINTS, max_transforms: int = MAX_TRANSFORMS,
                 start: bool = True, **changes: float) -> None:
        if model not in MODELS:
            raise ParameterError(f"model={model!r} is not allowed; allowed: {', '.join(MODELS)}")
        p = get_preset(preset)
        self.preset = p.name
        params = p.params.replace(**changes) if changes else p.params
        tau_end = p.tau_end if tau_end is None else tau_end
        if isinstance(tau_end, bool) or not isinstance(tau_end, (int, float)) or not tau_end > 0:
            raise ParameterError(f"tau_end={tau_end!r} is not allowed: the run length must be a number > 0")
        self.bounds = control_bounds(params, float(tau_end))
        self.out = Path(out)
        self.samples_per_period = samples_per_period
        self.max_points, self.max_transforms = max_points, max_transforms
        self._settings = Settings(params, model, float(tau_end))
        self._cond = threading.Condition()
        self._generation = 0
        self._wanted: tuple[int, float, Settings] | None = None
        self._closed = False
        self.history: list[Shown] = []
        self.current: Shown | None = None    # the full run in view
        if viewer == "desktop":
            viewer = DesktopViewer()
        elif isinstance(viewer, str) and viewer != "notebook":
            raise ParameterError(f"viewer={viewer!r} is not allowed; allowed: 'notebook', 'desktop' or a viewer object")
        self._own_viewer = viewer is None or viewer == "notebook"
        if self._own_viewer:
            from rerun.notebook import Viewer

            # dark as the desktop viewer: the white envelopes and labels are drawn for it
            viewer = Viewer(width=width, height=height, use_global_recording=False, theme="dark")
        self.viewer = viewer
        self._build_controls()
        self._worker = threading.Thread(target=self._work, name="gyroviz-explore", daemon=True)
        self._worker.start()
        if start:
            self.request()

    # controls ------------------------------------------------------------------------------
    def _build_controls(self) -> None:
        import ipywidgets as W  # type: ignore[import-untyped]

        p, s = self._settings.params, self._settings
        labels = {"sigma": "σ detuning", "omega_z": "ω_z rate", "c1": "c₁ drive damping",
                  "c2": "c₂ sense damping", "f0": "f₀ drive", "w": "w = ω₂/ω₁", "tau_end": "τ run length"}
        style = {"description_width": "9em"}
        layout = W.Layout(width="26em")

        def slider(name: str, value: float):
            b = self.bounds[name]
            if b.log:
                return W.FloatLogSlider(value=min(max(value, b.lo), b.hi), base=10, min=math.log10(b.lo),
                                        max=math.log10(b.hi), step=b.step, description=labels[name],
                                        readout_format=".3g", continuous_update=True, style=style, layout=layout)
            return W.FloatSlider(value=min(max(value, b.lo), b.hi), min=b.lo, max=b.hi, step=b.step,
                                 description=labels[name], readout_format=".4g" if name == "w" else ".3g",
                                 continuous_update=True, style=style, layout=layout)

        self.sliders = {name: slider(name, getattr(p, name)) for name in CONTROLS}
        self.sliders["tau_end"] = slider("tau_end", s.tau_end)
        self.together = W.Checkbox(value=p.c1 == p.c2, description="c₁ = c₂", indent=False,
                                   layout=W.Layout(width="8em"))
        self.model = W.Dropdown(options=list(MODELS), value=s.model, description="model", style=style,
                                layout=W.Layout(width="18em"))
        self.record_button = W.Button(description="record MCAP", icon="circle")
        self.snapshot_button = W.Button(description="snapshot", icon="camera")
        self.status = W.HTML(value="")
        self.picture = W.Image(format="png", layout=W.Layout(max_width="640px", display="none"))
        for name, w in self.sliders.items():
            w.observe(lambda change, name=name: self._moved(name, change["new"]), names="value")
        self.model.observe(lambda change: self._moved("model", change["new"]), names="value")
        def linked(change) -> None:
            if change["new"]:
                self._moved("c1", self.sliders["c1"].value)
        self.together.observe(linked, names="value")
        self.record_button.on_click(lambda _: self._task(self.record))
        self.snapshot_button.on_click(lambda _: self._task(self.snapshot))
        sl = self.sliders
        self.controls = W.VBox([
            W.HBox([W.VBox([sl["sigma"], sl["omega_z"], sl["f0"], sl["w"]]),
                    W.VBox([W.HBox([sl["c1"], self.together]), sl["c2"], sl["tau_end"], self.model])]),
            W.HBox([self.record_button, self.snapshot_button, self.status]),
            self.picture])

    def _moved(self, name: str, value) -> None:
        if name in ("c1", "c2") and self.together.value:
            other = self.sliders["c2" if name == "c1" else "c1"]
            if other.value != value:
                other.value = value  # its own observer comes back here with nothing left to do
                return
        self.request()

    def settings_from_controls(self) -> Settings:
        """The `Settings` the controls show (the c1 = c2 link applied)."""
        v = {name: float(w.value) for name, w in self.sliders.items()}
        if self.together.value:
            v["c2"] = v["c1"]
        tau_end = v.pop("tau_end")
        return Settings(self._settings.params.replace(**v), self.model.value, tau_end)

    def update(self, **changes) -> int:
        """Move controls from code (``sigma=1e-5, model="exact"``), as a person would; returns
        the generation that answers them. Values outside a control's range are clamped to it."""
        unknown = sorted(set(changes) - {*self.sliders, "model", "together"})
        if unknown:
            raise ParameterError(f"control {unknown[0]!r} is not allowed; allowed: "
                                 f"{', '.join([*self.sliders, 'model', 'together'])}")
        with self._hold():
            for name, value in changes.items():
                if name == "model":
                    self.model.value = value
                elif name == "together":
                    self.together.value = bool(value)
                else:
                    self.sliders[name].value = value
        return self.request()

    def _hold(self):
        """Several control changes from code as one request."""
        explorer = self

        class Hold:
            def __enter__(self):
                explorer._held = True

            def __exit__(self, *exc):
                explorer._held = False
        return Hold()

    _held = False

    def request(self) -> int:
        """Ask for the state the controls show; returns its generation."""
        if self._held:
            return self._generation
        settings = self.settings_from_controls()
        with self._cond:
            self._generation += 1
            self._wanted = (self._generation, time.perf_counter(), settings)
            self._settings = settings
            self._cond.notify_all()
            return self._generation

    @property
    def generation(self) -> int:
        return self._generation

    # the worker ----------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            with self._cond:
                while self._wanted is None and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                gen, t0, settings = self._wanted  # type: ignore[misc]
                self._wanted = None
            try:
                self._answer(gen, t0, settings)
            except Superseded:
                pass
            except GyrovizError as exc:
                self._shown(Shown(gen, "error", t0, time.perf_counter(), message=str(exc)))
            except Exception as exc:  # keep the worker alive; the notebook gets one line, the log the rest
                LOG.exception("explore: unexpected failure")
                self._shown(Shown(gen, "error", t0, time.perf_counter(), message=f"{type(exc).__name__}: {exc}"))

    def _check(self, gen: int) -> None:
        if gen != self._generation or self._closed:
            raise Superseded

    def _answer(self, gen: int, t0: float, settings: Settings) -> None:
        from gyroviz.core.simulate import simulate
        from gyroviz.viewer.log import auto_factors

        self._status(gen, "computing the slow flow …")
        what = f"{settings.model} model"
        p = settings.params
        k: float | str
        kt: float | str
        try:
            pv = preview(settings)
        except GyrovizError as exc:  # the full model says what happens; the slow flow only that it failed
            pv = None
            self._shown(Shown(gen, "error", t0, time.perf_counter(), message=f"slow flow: {exc}",
                              stage="preview"))
        self._check(gen)
        if pv is not None:
            rid = self._log(gen, "preview", lambda rec: log_preview(
                rec, pv, name=f"preview · {self.preset}", notes=[f"the {what} is being integrated"]))
            self._shown(Shown(gen, "preview", t0, time.perf_counter(), rid,
                              f"slow flow shown ({time.perf_counter() - t0:.2f} s); integrating the {what} …",
                              None, pv.envelope))
            env, branches, notes = pv.envelope, pv.branches, pv.notes
            peak = max(float(np.max(env.a1)), float(np.max(env.a2)), abs(p.phi0), abs(p.theta0))
            k, kt = auto_factors(peak, abs(p.omega_z) * settings.tau_end)
        else:
            env, branches, notes = None, None, ("slow flow not shown: it could not be integrated",)
            k = kt = "auto"

        def stop_if_outdated(start, stop, tau, y):
            self._check(gen)

        full = simulate(p, settings.tau_end, model=settings.model, samples_per_period=self.samples_per_period,
                        progress=False, callback=stop_if_outdated)
        self._check(gen)
        rid = self._log(gen, "full", lambda rec: log_state(
            rec, full, env, branches, name=f"{what} · {self.preset}", notes=notes, exaggerate=k,
            exaggerate_turn=kt, max_points=self.max_points, max_transforms=self.max_transforms))
        s = full.stats
        self._shown(Shown(gen, "full", t0, time.perf_counter(), rid,
                          f"{what}: {len(full):,} samples, {s.steps:,} steps in {s.elapsed_s:.2f} s "
                          f"(shown {time.perf_counter() - t0:.2f} s after the change)", full, env))

    def _log(self, gen: int, kind: str, write: Callable[[Any], Any]) -> str:
        """A fresh recording for one state, written by `write(rec)`, then made the one in view."""
        import rerun as rr

        rid = f"explore-{gen}-{kind}-{uuid.uuid4().hex[:8]}"
        rec = rr.RecordingStream(APP_ID, recording_id=rid, make_default=False, make_thread_default=False)
        self.viewer.add_recording(rec)
        write(rec)
        rec.flush()
        self._check(gen)  # a newer state may be on its way already: never switch back to this one
        self.viewer.set_active_recording(recording_id=rid)
        return rid

    def _shown(self, shown: Shown) -> None:
        with self._cond:
            self.history.append(shown)
            if shown.kind == "full":
                self.current = shown
            self._cond.notify_all()
        if shown.kind == "error":
            self._say(f"<span style='color:#e0455f'>{_html(shown.message)}</span>")
        elif shown.generation == self._generation:
            self._say(_html(shown.message))

    def _status(self, gen: int, text: str) -> None:
        if gen == self._generation:
            self._say(_html(text))

    def _say(self, html: str) -> None:
        self.status.value = html

    def wait(self, kind: str = "full", generation: int | None = None, timeout: float = 120.0) -> Shown:
        """Block until the state `kind` ("preview", "full") of `generation` (default the latest)
        is in the view, or it failed (an "error" `Shown`); for scripts, tests and benchmarks."""
        gen = self._generation if generation is None else generation
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for s in reversed(self.history):
                    if s.generation == gen and (s.kind == kind or (s.kind == "error" and s.stage == kind)):
                        return s
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"generation {gen} showed no {kind} state in {timeout:g} s")
                self._cond.wait(left)

    def close(self) -> None:
        """Stop the worker (a run under way stops at its next block)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._worker.join(timeout=30)

    # buttons -------------------------------------------------------------------------------
    def _task(self, fn: Callable[[], Any]) -> None:
        def go():
            try:
                fn()
            except GyrovizError as exc:
                self._say(f"<span style='color:#e0455f'>{_html(str(exc))}</span>")
            except Exception as exc:
                LOG.exception("explore: button failed")
                self._say(f"<span style='color:#e0455f'>{_html(f'{type(exc).__name__}: {exc}')}</span>")
        threading.Thread(target=go, name="gyroviz-explore-task", daemon=True).start()

    def _in_view(self) -> Shown:
        shown = self.current
        if shown is None or shown.generation != self._generation:
            raise GyrovizError("the full run of these settings is not in the view yet; press again when it is")
        return shown

    def record(self, name: str | None = None) -> Path:
        """Record the full run in view to ``OUT/NAME.mcap`` (`gyroviz.recording.Recorder`)."""
        from gyroviz.recording import Recorder

        shown = self._in_view()
        run = shown.run
        self._say("recording …")
        solver = {"tau_end": float(run.tau[-1]), "samples_per_period": run.samples_per_period,
                  "rtol": run.stats.rtol, "atol": run.stats.atol}
        recorder = Recorder(self.out, name, params=run.params, preset=self.preset, model=run.model, solver=solver,
                            config={"command": "explore", "preset": self.preset})
        with recorder:
            recorder.on_samples(0, len(run), run.tau, np.vstack([run.phi, run.dphi, run.theta, run.dtheta]))
            path = recorder.finish(run, shown.envelope)
        self._say(f"recorded {_html(str(path))} ({path.stat().st_size / 1e6:.1f} MB)")
        return path

    def snapshot(self, out: str | Path | None = None, size: tuple[int, int] = (1280, 720)) -> Path:
        """A PNG of the full run in view, rendered by a headless Rerun viewer, shown under the controls."""
        import rerun as rr

        from gyroviz.viewer.snapshot import snapshot

        shown = self._in_view()
        self._say("taking a snapshot …")
        out = Path(out) if out is not None else self.out / f"explore-{time.strftime('%Y%m%d-%H%M%S')}.png"
        with tempfile.TemporaryDirectory(prefix="gyroviz-explore-") as tmp:
            rrd = Path(tmp) / "state.rrd"
            rec = rr.RecordingStream(APP_ID, recording_id=f"snapshot-{uuid.uuid4().hex[:8]}", make_default=False,
                                     make_thread_default=False)
            rec.save(str(rrd))
            run = shown.run
            branches = response_branches(run.params, shown.envelope, [])
            log_state(rec, run, shown.envelope, branches, name=f"{run.model} model · {self.preset}",
                      max_points=self.max_points, max_transforms=self.max_transforms)
            rec.flush()
            rec.disconnect()
            snapshot(rrd, out, size=size)
        self.picture.value = out.read_bytes()
        self.picture.layout.display = ""
        self._say(f"snapshot {_html(str(out))}")
        return out

    # display -------------------------------------------------------------------------------
    def _ipython_display_(self) -> None:
        from IPython.display import display

        display(self.controls)
        if self._own_viewer:
            self.viewer.display()


def _html(text: str) -> str:
    import html

    return html.escape(text)


def explore(preset: str = "paper", **kwargs) -> Explorer:
    """Explore a preset interactively: controls and the Rerun viewer, in a notebook cell.

    ``gyroviz.explore()`` as the last line of a cell shows the controls (σ, ω_z, c₁ and c₂
    together or apart, f₀, w, the model, the run length), two buttons (record the run in view
    to MCAP, take a snapshot) and the viewer. Moving a control shows the slow-flow preview at
    once and the full model when it is integrated. Keyword arguments are those of `Explorer`.
    """
    return Explorer(preset, **kwargs)


__all__ = ["Bound", "DesktopViewer", "Explorer", "Preview", "Settings", "Shown", "control_bounds", "explore",
           "log_preview", "log_state", "preview"]
