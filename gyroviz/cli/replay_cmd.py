"""`gyroviz replay FILE.mcap`: show a recorded run in Rerun, through the same code as a live run."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("replay", help="show a recorded run (MCAP) in the Rerun viewer, without simulating",
                       description="Load a gyroviz MCAP recording (CRC-checked, bit-exact) and show it in "
                                   "the Rerun viewer exactly as `gyroviz run` shows a live run: 3D motion, "
                                   "angles with the recorded slow-flow envelope, energies, frequency response.")
    p.add_argument("file", metavar="FILE.mcap", help="the recording")
    g = p.add_argument_group("view")
    g.add_argument("--exaggerate", default="auto", metavar="K",
                   help="factor on phi and theta in the 3D view; 1 = true scale (default: the factor "
                        "the recording was made with)")
    g.add_argument("--exaggerate-turn", default="auto", metavar="K",
                   help="factor on the substrate turn Omega_z t in the 3D view (default auto)")
    g.add_argument("--analytic", action="store_true",
                   help="add a panel with the error of the analytic solution (30)-(31) against the run")
    g.add_argument("--no-response", action="store_true", help="skip the frequency-response curves")
    g.add_argument("--out", default="recordings", metavar="DIR", help="folder of the automatic .rrd (default recordings)")
    from gyroviz.viewer.sink import add_viewer_args

    add_viewer_args(p)
    p.set_defaults(func=execute)


def slow_envelope(recording):
    """The recorded envelope if it is a slow flow (what the viewer draws and fits against)."""
    env = recording.envelope
    return env if env is not None and hasattr(env, "phase1") else None


def execute(args) -> int:
    from gyroviz.cli.run_cmd import _response
    from gyroviz.recording import load
    from gyroviz.viewer import open_sink
    from gyroviz.viewer.log import parse_factor
    from gyroviz.viewer.show import recorded_exaggeration, show_run

    recording = load(args.file)
    if recording.rate is not None:
        return _replay_sensor(args, recording)
    run_ = recording.run
    p = run_.params
    state = "complete" if recording.complete else f"INCOMPLETE ({recording.state}: {recording.status.get('message', '')})"
    print(f"gyroviz replay: {Path(args.file).name}: preset {recording.preset or '-'}, model {run_.model}, "
          f"{len(run_):,} samples, tau 0..{run_.tau[-1]:.6g} (t = {run_.t[-1]:.4g} s), {state}")
    envelope = slow_envelope(recording)
    notes = [f"replayed from {args.file} ({state})"]
    branches = None if args.no_response else _response(p, envelope, notes)
    for option in ("exaggerate", "exaggerate_turn"):  # refuse a bad factor before any work
        parse_factor(getattr(args, option), 1.0, "--" + option.replace("_", "-"))
    exaggerate = recorded_exaggeration(recording.metadata, args.exaggerate)
    with open_sink(args, f"{recording.name}-replay", recordings_dir=args.out) as sink:
        info = show_run(sink, run_, envelope, branches, exaggerate=exaggerate, exaggerate_turn=args.exaggerate_turn,
                        analytic=args.analytic, name=f"{recording.name} · replay", notes=notes)
        print(f"  viewer: {info.decimation}; 3D angles ×{info.exaggerate:g} (1 = true scale); "
              f"logged in {info.elapsed_s:.1f} s")
    return 0


def _replay_sensor(args, recording) -> int:
    """A run under a rate profile: the sensor view, as `gyroviz sensor` draws it."""
    from gyroviz.errors import ParameterError
    from gyroviz.viewer import open_sink
    from gyroviz.viewer.log import parse_factor
    from gyroviz.viewer.sensor_view import describe, show_sensor

    run_ = recording.run
    state = "complete" if recording.complete else f"INCOMPLETE ({recording.state}: {recording.status.get('message', '')})"
    unit = recording.config.get("config", {}).get("unit", "deg/s") if isinstance(recording.config, dict) else "deg/s"
    unit = unit if unit in ("deg/s", "rad/s") else "deg/s"
    print(f"gyroviz replay: {Path(args.file).name}: preset {recording.preset or '-'}, model {run_.model}, "
          f"{len(run_):,} samples, t = 0..{run_.t[-1]:.4g} s, rate profile "
          f"{describe(recording.rate, run_.params.omega1, unit)}, {state}")
    if args.analytic:
        raise ParameterError("--analytic is not allowed for a recording under a rate profile: its sensor view "
                             "has no panel for the analytic solution (a constant-rate recording has)")
    for option in ("exaggerate", "exaggerate_turn"):  # refuse a bad factor before any work
        parse_factor(getattr(args, option), 1.0, "--" + option.replace("_", "-"))
    with open_sink(args, f"{recording.name}-replay", recordings_dir=args.out) as sink:
        # `gyroviz sensor` picks its 3D factors when it draws (its recording keeps none): so does replay
        show_sensor(sink, recording, unit=unit, exaggerate=args.exaggerate, exaggerate_turn=args.exaggerate_turn)
        print("  viewer: the sensor view (true and demodulated rate, error, quadrature, θ; "
              f"substrate turned by ψ(t)){'' if recording.sensor is not None else ', demodulated from the samples'}")
    return 0
