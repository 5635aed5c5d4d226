"""`gyroviz run`: simulate with the slow flow alongside, record to MCAP, show it in Rerun.

With no arguments: the paper preset from rest until steady state; the viewer is spawned if
there is a display, else the run is saved to recordings/NAME.rrd and the command that opens
it is printed. Every run is recorded to OUT/NAME.mcap.
"""

from __future__ import annotations

import math
import time

import numpy as np

from gyroviz.cli.common import (
    add_param_args,
    add_solver_args,
    params_from_args,
    tau_end_from_args,
)
from gyroviz.errors import GyrovizError, ParameterError
from gyroviz.presets import get_preset


def register(sub) -> None:
    p = sub.add_parser(
        "run", help="simulate, record and show a run in the Rerun viewer (the main job)",
        description="Simulate the gyroscope (default: the paper preset from rest until steady state) "
                    "with the multiple-scales slow flow and the frequency response alongside, record "
                    "it to OUT/NAME.mcap, and show it in the Rerun viewer. Without a display the "
                    "viewer data is saved to OUT/NAME.rrd and the command that opens it is printed.")
    add_param_args(p)
    add_solver_args(p)
    g = p.add_argument_group("view")
    g.add_argument("--exaggerate", default="auto", metavar="K",
                   help="factor on phi and theta in the 3D view; 1 = true scale (default auto: the "
                        "peak angle near 20 degrees, a 1-2-5 value, shown in the view)")
    g.add_argument("--exaggerate-turn", default="auto", metavar="K",
                   help="factor on the substrate turn Omega_z t in the 3D view (default auto: 1 if the "
                        "run turns a quarter turn or more)")
    g.add_argument("--analytic", action="store_true",
                   help="add a panel with the error of the analytic solution (30)-(31) against the run "
                        "(its maximum over each drive period)")
    g.add_argument("--max-points", type=int, default=None, metavar="N",
                   help="plotted points per series before min/max decimation (default 200000)")
    g.add_argument("--max-transforms", type=int, default=None, metavar="N",
                   help="3D poses per body before striding (default 1000000; a thinned run keeps 4 per "
                        "drive period; a budget at or above the sample count keeps every pose)")
    r = p.add_argument_group("recording")
    r.add_argument("--name", default=None, help="recording name (default: PRESET-YYYYMMDD-HHMMSS)")
    r.add_argument("--out", default="recordings", metavar="DIR",
                   help="folder of the MCAP recording and of the automatic .rrd (default recordings)")
    from gyroviz.viewer.sink import add_viewer_args

    add_viewer_args(p)
    p.set_defaults(func=execute, quick_exit=True)  # it closes what it writes: no teardown needed


def _positive(name: str, value):
    if value is not None and value < 2:
        raise ParameterError(f"--{name} {value} is not allowed: an integer >= 2")
    return value


def execute(args) -> int:
    from gyroviz.cli.simulate_cmd import settings_from_args
    from gyroviz.core.simulate import check_fits_in_memory, simulate
    from gyroviz.recording import Recorder
    from gyroviz.viewer import log as vlog
    from gyroviz.viewer.show import show_run
    from gyroviz.viewer.sink import abort, deferred, plan_sink

    t_wall = time.perf_counter()
    params = params_from_args(args)
    tau_end = tau_end_from_args(args)
    settings = settings_from_args(args, tau_end)  # every solver option checked before any work
    preset = get_preset(args.preset)
    max_points = _positive("max-points", args.max_points) or vlog.MAX_POINTS
    max_transforms = _positive("max-transforms", args.max_transforms) or vlog.MAX_TRANSFORMS
    for option in ("exaggerate", "exaggerate_turn"):  # refuse a bad factor before any work
        vlog.parse_factor(getattr(args, option), 1.0, option.replace("_", "-"))
    print(f"gyroviz run: preset {preset.name} ({preset.description})" if not (args.config or args.sets)
          else f"gyroviz run: preset {preset.name} with overrides")
    # the slow flow first: it is cheap and it sets the exaggeration before anything is written
    envelope, notes = _slow_flow(params, tau_end)
    k, kt = _exaggeration(args, params, tau_end, envelope)

    recorder = Recorder(args.out, args.name, params=params, preset=args.preset, solver=settings,
                        config={"command": "run", "preset": args.preset, "config": args.config, "set": args.sets},
                        exaggerate=k)
    check_fits_in_memory(params, settings)  # before the recording's file is created
    # Every check of the sink is made before simulating (a bad --connect fails at once). rerun
    # and the rest of the viewer are imported, and the response branches computed, while the
    # integration runs, which leaves the interpreter free: started earlier, the imports would
    # hold up the slow flow's first call (numba loading its cache needs the interpreter too).
    # The layout follows the logged data (units, ranges), so it is sent after logging.
    plan = None if deferred(args) else plan_sink(args, recorder.name, recordings_dir=args.out)
    sink = None
    try:
        with recorder:
            loading = _Beside(_preload if plan is not None else None)
            response = _Beside(_response if plan is not None else None, params, envelope, notes)
            result = simulate(params, settings=settings, callback=recorder.on_samples, energy=plan is not None)
            mcap = recorder.finish(result, envelope)
        _report_run(result)
        # the end state and the beat (numpy over the whole run, mostly without the interpreter
        # lock) are computed beside the logging, which needs them only for the summary, last
        analysis = _Beside(_analyse, result)
        if plan is None:  # no viewer and no --save: the MCAP is enough, `gyroviz view` rebuilds the .rrd
            _report_state(result, envelope, mcap, *analysis.result())
            print(f"  viewer: none ({'--headless' if args.headless else 'no display'}); show it with: gyroviz view "
                  f"{mcap}   (rebuilds the viewer file from the recording)")
            print(f"  done in {time.perf_counter() - t_wall:.1f} s")
            return 0
        branches = response.result()
        loading.result()
        sink = plan.open()
        info = show_run(sink, result, envelope, branches, exaggerate=k, exaggerate_turn=kt, analytic=args.analytic,
                        max_points=max_points, max_transforms=max_transforms,
                        steady=lambda: analysis.result()[0], beat=lambda: analysis.result()[1],
                        name=f"{recorder.name} · {preset.name}", notes=[f"recording: {mcap}", *notes])
        _report_state(result, envelope, mcap, *analysis.result())
    except BaseException:
        abort(sink, plan)
        raise
    print(f"  viewer: {info.decimation}; 3D angles ×{k:g}, substrate turn ×{kt:g} (1 = true scale); "
          f"logged in {info.elapsed_s:.1f} s")
    print("".join(f"  {note}\n" for note in (info.motion.notes if info.motion else ())), end="")
    sink.finish()
    print(f"  done in {time.perf_counter() - t_wall:.1f} s")
    return 0


#: what showing a run imports, loaded beside the integration (by name: nothing here is
#: used directly, and an import statement would read as unused)
PRELOAD = ("rerun", "pyarrow", "gyroviz.core.beat", "gyroviz.core.residual", "gyroviz.core.strobe",
           "gyroviz.geometry", "gyroviz.geometry.clearance", "gyroviz.viewer.blueprint", "gyroviz.viewer.log",
           "gyroviz.viewer.response", "gyroviz.viewer.summary")


def _preload() -> None:
    """Import what showing the run needs (rerun above all, a third of a second) and make the
    first conversions: called on a thread while the compiled integrator runs without the
    interpreter lock. A failing import is left to be raised where the module is needed."""
    import importlib

    try:
        for name in PRELOAD:
            importlib.import_module(name)
        import sys

        pa, rr = sys.modules["pyarrow"], sys.modules["rerun"]
        with _without_pandas():
            pa.array(np.zeros(1))
        rr.ViewCoordinates.RIGHT_HAND_Z_UP.as_component_batches()
        rr.Scalars.columns(scalars=np.zeros(1))
        rr.Transform3D.columns(quaternion=np.array([[0.0, 0.0, 0.0, 1.0]]))
        rr.TimeColumn("t", duration=np.zeros(1))
    except Exception:
        pass


class _without_pandas:
    """Within it, pandas cannot be imported. pyarrow imports pandas, if it is installed, on
    its first conversion to tell pandas objects apart (a fifth of a second of CPU, beside an
    integration that needs the other core); told that there is none, it keeps to numpy for
    the rest of the process. A pandas imported already, or after, is left alone."""

    def __enter__(self):
        import sys

        self._finder = _NoPandas()
        if "pandas" not in sys.modules:
            sys.meta_path.insert(0, self._finder)
        return self

    def __exit__(self, *exc) -> None:
        import sys

        if self._finder in sys.meta_path:
            sys.meta_path.remove(self._finder)


class _NoPandas:
    """A `sys.meta_path` finder that refuses pandas."""

    def find_spec(self, name, path=None, target=None):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError(f"{name} is not loaded while gyroviz run logs to Rerun")
        return None


class _Beside:
    """``_Beside(fn, *args)`` runs ``fn(*args)`` on a daemon thread from now on; ``result()``
    waits for it and returns its value or raises its exception (None, at once, for `fn` None)."""

    def __init__(self, fn, *args) -> None:
        import threading

        self._value = None
        self._error: BaseException | None = None
        self._thread = (threading.Thread(target=self._call, args=(fn, args), name="gyroviz-beside", daemon=True)
                        if fn is not None else None)
        if self._thread is not None:
            self._thread.start()

    def _call(self, fn, args) -> None:
        try:
            self._value = fn(*args)
        except BaseException as exc:  # handed to result(), on the caller's thread
            self._error = exc

    def result(self):
        if self._thread is not None:
            self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value


def _slow_flow(params, tau_end: float):
    """The slow-flow envelope on one point per drive period (None, with a note, if it fails)."""
    from gyroviz.core.slowflow import slow_flow

    grid = np.arange(0.0, tau_end, params.drive_period)
    try:
        return slow_flow(params, tau=grid), []
    except GyrovizError as exc:
        return None, [f"slow flow not shown: {exc}"]


def _exaggeration(args, params, tau_end: float, envelope) -> tuple[float, float]:
    """The 3D factors, known before simulating: the automatic ones from the slow-flow peak."""
    from gyroviz.viewer.log import auto_factors, parse_factor

    peak = max(float(np.max(envelope.a1)), float(np.max(envelope.a2))) if envelope is not None else 0.0
    k_auto, kt_auto = auto_factors(max(peak, abs(params.phi0), abs(params.theta0)), abs(params.omega_z) * tau_end)
    return (parse_factor(args.exaggerate, k_auto, "--exaggerate"),
            parse_factor(args.exaggerate_turn, kt_auto, "--exaggerate-turn"))


def _response(params, envelope, notes: list):
    """Branches over a detuning window around the resonance (None without a drive)."""
    if not params.f0 > 0:
        notes.append("frequency response not shown: no drive (f0 = 0), the motion is a free decay")
        return None
    from gyroviz.core.detuning import detuning_window
    from gyroviz.core.response import frequency_response

    peak = float(np.max(envelope.a1)) if envelope is not None else 0.0
    lo, hi = detuning_window(params, peak)
    try:
        return frequency_response(params, np.linspace(lo, hi, 401))
    except GyrovizError as exc:
        notes.append(f"frequency response not shown: {exc}")
        return None


def _analyse(result):
    """The end state (None for a run shorter than a drive period) and the beat of `result`."""
    from gyroviz.core.beat import run_beat

    return result.end_state(), run_beat(result)


def _report_run(result) -> None:
    """Print what was simulated."""
    p = result.params
    s = result.stats
    print(f"  simulated {result.model} equations, tau 0..{result.tau[-1]:.6g} (t = {result.tau[-1] / p.omega1:.4g} s at "
          f"omega1 = 2pi*{p.omega1 / (2 * math.pi):.6g} Hz): {len(result):,} samples, {s.steps:,} steps in "
          f"{s.elapsed_s:.1f} s")


def _report_state(result, envelope, mcap, ss, b) -> None:
    """Print the end state `ss`, the beat `b` and what was recorded."""
    from gyroviz.viewer.summary import seconds

    p = result.params
    if ss is not None:
        settle = max(ss.settle_tau_phi, ss.settle_tau_theta)
        when = ("free decay, f0 = 0" if not p.f0 > 0 else "not settled: run longer" if math.isnan(settle)
                else f"settles at t = {settle / p.omega1:.3g} s")
        slow = (f"; slow flow {envelope.a1[-1]:.4g}, {envelope.a2[-1]:.4g}" if envelope is not None else "")
        print(f"  end state: a1 = {ss.a1:.4g} rad, a2 = {ss.a2:.4g} rad{slow} ({when})")
    measured = (f"{seconds(b.measured_s)} measured" if math.isfinite(b.measured_tau)
                else "not measurable (fewer than two envelope maxima)")
    print(f"  beat period: {measured}, {seconds(b.predicted_s)} predicted (2pi/omega_z); "
          f"{b.exchanges} drive->sense exchange{'s' if b.exchanges != 1 else ''} seen")
    print(f"  recorded {mcap} ({mcap.stat().st_size / 1e6:.1f} MB)")
