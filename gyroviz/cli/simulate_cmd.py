"""`gyroviz simulate`: integrate the equations of motion and report the steady state."""

from __future__ import annotations

import sys

from gyroviz import __version__
from gyroviz.cli.common import (
    add_param_args,
    add_solver_args,
    params_from_args,
    params_source,
    print_json,
    tau_end_from_args,
)
from gyroviz.core.simulate import StreamedRun, check_fits_in_memory, simulate
from gyroviz.errors import GyrovizError


def register(sub) -> None:
    p = sub.add_parser("simulate", help="integrate the equations of motion; print the steady state",
                       description="Integrate the exact or cubic equations of motion and print the "
                                   "first-harmonic fit over the last 200 drive periods, and for each mode "
                                   "whether it has settled (its per-period amplitude within 1 % of the fit "
                                   "over the last quarter of the run). Run length: --tau-end, else the "
                                   "preset's, else (with --config) ten damping times 2/c.")
    add_param_args(p)
    add_solver_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    r = p.add_argument_group("recording")
    r.add_argument("--record", action="store_true", help="record the run to OUT/NAME.mcap while it runs")
    r.add_argument("--name", default=None, help="recording name (default: PRESET-YYYYMMDD-HHMMSS)")
    r.add_argument("--out", default="recordings", metavar="DIR", help="folder of the recording (default recordings)")
    v = p.add_argument_group("viewer (streamed: memory bounded whatever the run's length)")
    v.add_argument("--save", metavar="FILE.rrd", default=None,
                   help="log the run to FILE.rrd for the Rerun viewer while it runs (never overwrites)")
    v.add_argument("--connect", nargs="?", const=True, default=None, metavar="URL",
                   help="stream the run to a running Rerun viewer while it runs (default URL "
                        "rerun+http://127.0.0.1:9876/proxy)")
    p.set_defaults(func=execute, quick_exit=True)  # it closes what it writes: no teardown needed


def summary(run, periods: int = 200, steady=None) -> dict:
    """The JSON summary of `run`: a `Run`, or a `StreamedRun` with its end state `steady`
    (`gyroviz.core.streamed_steady.SteadyStream.end_state`, None for a run shorter than a
    drive period)."""
    streamed = isinstance(run, StreamedRun)
    ss = steady if streamed else run.end_state(periods)  # None (JSON null) for a run shorter than a period
    tau_end = float(run.tau_last) if streamed else float(run.tau[-1])
    get = lambda name: getattr(ss, name) if ss is not None else None  # noqa: E731
    return {
        "a1": get("a1"), "a2": get("a2"), "phase_lag1": get("Psi1"), "phase_lag2": get("Psi2"),
        "settle_tau_phi": get("settle_tau_phi"), "settle_tau_theta": get("settle_tau_theta"),
        "settled_phi": get("settled_phi"), "settled_theta": get("settled_theta"),
        "drift_phi": get("drift_phi"), "drift_theta": get("drift_theta"),
        "peak_a1": get("peak_a1"), "peak_a2": get("peak_a2"),
        "fit_periods": get("periods") or 0,
        "model": run.model, "tau_end": tau_end, "t_end_s": tau_end / run.params.omega1,
        "samples": len(run), "samples_per_period": run.samples_per_period,
        "steps": run.stats.steps, "rejected": run.stats.rejected, "nfev": run.stats.nfev,
        "elapsed_s": run.stats.elapsed_s, "rtol": run.stats.rtol, "atol": run.stats.atol,
        "params": run.params.to_dict(), "version": __version__,
    }


def _duration(seconds: float) -> str:
    return f"{seconds * 1e3:.4g} ms" if seconds < 1 else f"{seconds:.4g} s"


def settings_from_args(args, tau_end: float):
    """The run's `SolverSettings` from the solver options (checked here, once)."""
    from gyroviz.core.settings import SolverSettings

    return SolverSettings(tau_end, args.model, args.samples_per_period, args.rtol, args.atol)


def _simulate_streamed(args, params, settings):
    """simulate() streamed into a Recorder (see gyroviz.recording) if --record, and into a Rerun
    sink (`gyroviz.viewer.stream.ViewStream`) if --save or --connect: a fixed window of samples
    is held whatever the run's length, and the end state is kept as the blocks pass
    (`SteadyStream`). The recorder refuses, before any file exists, a run the disk cannot hold;
    a --save file that exists is refused before any work. Returns (the `StreamedRun`, its end
    state, the recording's path or None, the viewer sink's lines to print)."""
    import contextlib

    from gyroviz.core.streamed_steady import SteadyStream
    from gyroviz.recording import Recorder
    from gyroviz.recording.writer import default_name

    recorder = None
    if args.record:
        recorder = Recorder(args.out, args.name, params=params, preset=args.preset, solver=settings,
                            config={"command": "simulate", "preset": args.preset, "config": args.config,
                                    "set": args.sets})
    name = recorder.name if recorder is not None else default_name(args.preset)
    plan = sink = None
    said: list[str] = []  # printed after the summary
    if args.save is not None or args.connect is not None:
        from gyroviz.viewer.sink import plan_sink

        plan = plan_sink(args, name, recordings_dir=args.out, say=said.append)
    try:
        with recorder if recorder is not None else contextlib.nullcontext():
            callback = recorder.on_samples if recorder is not None else None
            view = None
            if plan is not None:
                sink = plan.open()
                view, envelope = _view_stream(sink, params, settings, callback)
                callback = view
            stream = SteadyStream(params.p, settings.samples_per_period, then=callback)
            result = simulate(params, settings=settings, callback=stream, keep=False)
            recording = recorder.finish(result, _slow_flow(result)) if recorder is not None else None
        steady = stream.end_state(params.drive_period)
        if view is not None and sink is not None:
            notes = [f"recording: {recording}"] if recording is not None else []
            view.finish(result, envelope, steady, None if envelope is not None else stream.envelope(),
                        name=f"{name} · {args.preset}", notes=notes)
            sink.finish()
    except BaseException:
        if plan is not None:  # an open sink has a plan
            from gyroviz.viewer.sink import abort

            abort(sink, plan)
        raise
    return result, steady, recording, said


def _view_stream(sink, params, settings, then):
    """The `ViewStream` of a run into `sink`, with the 3D factors `gyroviz run` picks (from
    the slow flow's peak, which is also the envelope drawn: None if it fails)."""
    import numpy as np
    import rerun as rr

    from gyroviz.core.exaggeration import auto_factors
    from gyroviz.core.slowflow import slow_flow
    from gyroviz.viewer.decimate import stride
    from gyroviz.viewer.log import MAX_POINTS, MAX_TRANSFORMS
    from gyroviz.viewer.stream import ViewStream

    # the drive periods `gyroviz run` draws the slow flow at (one in `es` past the plotting
    # budget), and the last: a long run's one point per period would cost memory for nothing
    grid = np.arange(0.0, settings.tau_end, params.drive_period)
    es = stride(len(grid), MAX_POINTS)
    drawn = grid[::es]
    if drawn[-1] != grid[-1] and len(drawn) < MAX_POINTS:  # the summary's "at the end", within the budget
        drawn = np.append(drawn, grid[-1])
    try:
        envelope = slow_flow(params, tau=drawn)
        peak = max(float(np.max(envelope.a1)), float(np.max(envelope.a2)))
    except GyrovizError:
        envelope, peak = None, 0.0
    k, kt = auto_factors(max(peak, abs(params.phi0), abs(params.theta0)), abs(params.omega_z) * settings.tau_end)
    view = ViewStream(rr, sink.rec, params, settings.model, settings.samples(params.drive_period),
                      settings.samples_per_period, k=k, kt=kt, max_points=MAX_POINTS, max_transforms=MAX_TRANSFORMS,
                      then=then)
    return view, envelope


def execute(args) -> int:
    params = params_from_args(args)
    settings = settings_from_args(args, tau_end_from_args(args))
    steady = None
    said: list[str] = []
    if args.name is not None and not getattr(args, "record", False):
        from gyroviz.errors import ParameterError

        raise ParameterError(f"--name {args.name!r} is not allowed without --record")
    if getattr(args, "save", None) is not None and getattr(args, "connect", None) is not None:
        from gyroviz.errors import ParameterError

        raise ParameterError("--save and --connect together are not allowed: the run goes to one viewer sink, "
                             "a file or a running viewer")
    viewer = getattr(args, "save", None) is not None or getattr(args, "connect", None) is not None
    if getattr(args, "record", False) or viewer:
        result, steady, recording, said = _simulate_streamed(args, params, settings)
    else:
        check_fits_in_memory(params, settings)
        result, recording = simulate(params, settings=settings), None
    s = summary(result, steady=steady)
    if recording is not None:
        s["recording"] = str(recording)
    if getattr(args, "save", None) is not None:
        s["rrd"] = str(args.save)
    if args.json:
        print_json(s)
        print("".join(f"{line}\n" for line in said), end="", file=sys.stderr)
        return 0
    print(f"gyroviz simulate: {params_source(args)}, model {s['model']}, tau 0..{s['tau_end']:.6g} "
          f"({_duration(s['t_end_s'])} at omega1 = {params.omega1:.6g} rad/s), {s['samples']} samples")
    if s["a1"] is None:
        print("  no steady-state fit: the run is shorter than one drive period")
    else:
        both = s["settled_phi"] and s["settled_theta"]
        print(f"  {'steady state' if both else 'first harmonic'}, fit over the last {s['fit_periods']} drive periods "
              f"(phi ~ a cos(p tau - Psi)){'' if both else '; NOT a steady state yet, run longer'}:")
        for k, (ang, mode) in enumerate((("phi", "drive"), ("theta", "sense")), start=1):
            if s[f"settled_{ang}"]:
                state = f"settled since tau = {s[f'settle_tau_{ang}']:.6g}"
            else:
                drift = s[f"drift_{ang}"]
                state = "NOT settled: " + (f"amplitude moves {100 * drift:.3g} % in the last quarter of the run"
                                           if drift is not None else "no amplitude to settle to")
            print(f"    a{k} = {s[f'a{k}']:.6g} rad   Psi{k} = {s[f'phase_lag{k}']:+.6f} rad   ({mode}) {state}")
        print(f"  envelope peaks: a1 = {s['peak_a1']:.6g}, a2 = {s['peak_a2']:.6g}")
    print(f"  solver: {s['steps']} steps ({s['rejected']} rejected), {s['nfev']} RHS evaluations, "
          f"{s['elapsed_s']:.3f} s (rtol {s['rtol']:g}, atol {s['atol']:g})")
    if recording is not None:
        print(f"  recorded {recording} ({recording.stat().st_size / 1e6:.1f} MB)")
    print("".join(f"{line}\n" for line in said), end="")
    return 0


def _slow_flow(run):
    """The slow-flow envelope the recording stores beside the run (None, said, if it fails)."""
    from gyroviz.core.slowflow import slow_flow

    try:
        return slow_flow(run.params, float(run.tau_last if isinstance(run, StreamedRun) else run.tau[-1]))
    except GyrovizError as exc:
        print(f"gyroviz simulate: slow flow not recorded: {exc}", file=sys.stderr)
        return None
