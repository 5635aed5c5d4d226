"""`gyroviz sensor`, `scale-factor`, `step-response`, `bandwidth`: the gyroscope as a rate sensor."""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Iterator
from typing import Any

import numpy as np

from gyroviz.cli.common import (
    add_param_args,
    params_from_args,
    params_source,
    print_json,
)
from gyroviz.errors import GyrovizError, ParameterError, SimulationError

UNITS = {"deg/s": math.pi / 180.0, "rad/s": 1.0}


def _common(p, *, default_preset: str = "sensor") -> None:
    add_param_args(p)
    p.set_defaults(preset=default_preset)
    p.add_argument("--unit", default="deg/s", choices=tuple(UNITS), help="rate unit (default: deg/s)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--figure", metavar="PNG", type=_figure_path,
                   help=f"also write a matplotlib figure to this file ({', '.join('.' + f for f in FIGURE_FORMATS)})")


FIGURE_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "webp", "eps", "ps", "tif", "tiff")


def _figure_path(text: str) -> str:
    """An argparse type: a file name whose ending names a format matplotlib writes (checked
    before the run, which may be long)."""
    import argparse
    from pathlib import Path

    if Path(text).suffix.lower().lstrip(".") not in FIGURE_FORMATS:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: the file name must end in one of "
                                         + ", ".join("." + f for f in FIGURE_FORMATS))
    return text


def register(sub) -> None:
    p = sub.add_parser("sensor", help="run a rate profile; demodulated rate and quadrature against the true rate",
                       description="Simulate the sensor under a time-varying rate and demodulate its output. "
                                   "--rate KIND:KEY=VALUE,... in physical units: rates in --unit, times in s, "
                                   "frequencies in Hz; kinds constant (w0), step (w0, w1, rise, t0), ramp "
                                   "(w0, w1, duration, t0), sine (amplitude, freq, w0, t0), chirp (amplitude, "
                                   "freq0, freq1, duration, w0, t0).")
    _common(p)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--rate", metavar="SPEC", help="e.g. step:w1=100,rise=0.002,t0=0.001 or sine:amplitude=50,freq=20")
    g.add_argument("--rate-table", metavar="FILE", help="piecewise-linear table: CSV (t [s], rate) or TOML (t, rate)")
    p.add_argument("--duration", type=float, metavar="S", help="run length in seconds (default: the preset's)")
    p.add_argument("--model", default="cubic", choices=("cubic", "exact"), help="equations of motion")
    p.add_argument("--rows", type=int, default=12, metavar="N", help="rows of the printed table (default 12)")
    p.add_argument("--agc-time", type=float, metavar="S",
                   help="hold the drive amplitude with a loop on f0 of this time constant (s), updated once per "
                        "drive period; the run then starts on the steady motion at rest")
    p.add_argument("--rrd", metavar="FILE", help="write the sensor view for the Rerun viewer to this .rrd "
                                                 "(gyroviz view FILE / gyroviz snapshot FILE)")
    r = p.add_argument_group("recording")
    r.add_argument("--record", action="store_true",
                   help="record the run to OUT/NAME.mcap while it runs, with the rate profile, psi(t), Omega_z(t) "
                        "and the demodulated channels (gyroviz replay / view / compare show them)")
    r.add_argument("--name", default=None, help="recording name (default: PRESET-YYYYMMDD-HHMMSS)")
    r.add_argument("--out", default="recordings", metavar="DIR", help="folder of the recording (default recordings)")
    p.set_defaults(func=run_sensor)

    p = sub.add_parser("scale-factor", help="steady output vs rate: scale factor, nonlinearity, full-scale range",
                       description="Steady rate-channel output over a rate range from the slow flow, swept "
                                   "outward from 0 and back (a multi-valued response shows as two outputs).")
    _common(p)
    p.add_argument("--range", dest="rate_range", type=float, metavar="R",
                   help="rates from -R to R in --unit (default: the preset's full scale, else 300 deg/s)")
    p.add_argument("--points", type=int, default=41, metavar="N", help="rates in the range (default 41)")
    p.add_argument("--agc", action="store_true", help="hold the drive amplitude by adjusting f0 (amplitude control)")
    p.set_defaults(func=run_scale_factor)

    p = sub.add_parser("step-response", help="rise time, overshoot, settling and ringing after a rate step",
                       description="The slow flow's rate-channel output after a smooth step of the rate.")
    _common(p)
    p.add_argument("--step", type=float, metavar="R", help="final rate in --unit (default: a third of full scale)")
    p.add_argument("--rise", type=float, metavar="S", help="rise time of the step in s (default: 0.2/c2 in tau)")
    p.add_argument("--agc-time", type=float, metavar="S",
                   help="hold the drive amplitude by an integrating loop on f0 with this time constant (s)")
    p.set_defaults(func=run_step)

    p = sub.add_parser("bandwidth", help="gain and phase vs rate frequency; -3 dB point; mechanical estimate",
                       description="Small-signal transfer function of the rate channel from the linearised slow flow.")
    _common(p)
    p.add_argument("--bias", type=float, default=0.0, metavar="R", help="rate about which to linearise, in --unit")
    p.set_defaults(func=run_bandwidth)


def _full_scale(args, params) -> float:
    """The range in omega_z: --range, else the preset's full scale, else 300 deg/s."""
    from gyroviz.presets import get_preset

    if getattr(args, "rate_range", None) is not None:
        r = args.rate_range
        if not (math.isfinite(r) and r > 0):
            raise ParameterError(f"--range {r} is not allowed: a finite rate > 0")
        return r * UNITS[args.unit] / params.omega1
    dps = get_preset(args.preset).full_scale_dps or 300.0
    return dps * UNITS["deg/s"] / params.omega1


def _to_unit(args, params, wz):
    return np.asarray(wz) * params.omega1 / UNITS[args.unit]


def _parse_rate(spec: str, omega1: float, unit: str):
    from gyroviz.core.rate import RateProfile

    kind, _, rest = spec.partition(":")
    values = {}
    for item in filter(None, rest.split(",")):
        key, eq, text = item.partition("=")
        if not eq:
            raise ParameterError(f"--rate item {item!r} is not allowed: KEY=VALUE pairs after 'KIND:'")
        try:
            values[key.strip()] = float(text)
        except ValueError:
            raise ParameterError(f"--rate {key.strip()}={text!r} is not a number") from None
    return RateProfile.physical(kind.strip(), omega1, unit=unit, **values)


def run_sensor(args) -> int:
    from gyroviz.core import sensor
    from gyroviz.core.demod import demodulate
    from gyroviz.core.rate import read_table
    from gyroviz.core.settings import SolverSettings
    from gyroviz.core.simulate import simulate
    from gyroviz.presets import get_preset

    params = params_from_args(args)
    profile = (read_table(args.rate_table, params.omega1, unit=args.unit) if args.rate_table
               else _parse_rate(args.rate, params.omega1, args.unit))
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ParameterError(f"--duration {args.duration} is not allowed: a finite time > 0 in s")
    tau_end = args.duration * params.omega1 if args.duration else get_preset(args.preset).tau_end
    if args.rows < 1:
        raise ParameterError(f"--rows {args.rows} is not allowed: at least 1")
    if args.name is not None and not args.record:
        raise ParameterError(f"--name {args.name!r} is not allowed without --record")
    sensor.check_rate(params, profile)
    cal = sensor.calibrate(params)
    settings = SolverSettings(tau_end, args.model)
    if args.agc_time is not None and not (math.isfinite(args.agc_time) and args.agc_time > 0):
        raise ParameterError(f"--agc-time {args.agc_time} is not allowed: a finite time constant > 0 in s")
    loop = None
    try:
        if args.agc_time is not None:
            from gyroviz.core.agc import at_rest_steady, simulate_agc

            params = at_rest_steady(params)
            loop = simulate_agc(params, tau_end, agc_time=args.agc_time * params.omega1, rate=profile,
                                model=args.model)
        if args.record:
            run, recording = _simulate_recorded(args, params, settings, profile, cal, loop)
        else:
            run, recording = (simulate(params, settings=settings, rate=profile) if loop is None else loop.run), None
    except SimulationError as exc:
        found = re.search(r"tau=([-+0-9.eE]+)", str(exc))
        if "escaped" not in str(exc) or not found or args.agc_time is not None:
            raise  # with the loop its own message says what to change
        tau = float(found.group(1))
        raise SimulationError(
            f"the rate {float(profile(tau)) * params.omega1 / UNITS[args.unit]:.4g} {args.unit} at "
            f"t={tau / params.omega1:.4g} s is past the escape: {exc}") from None
    dem = recording[1] if recording else demodulate(run.tau, run.phi, run.theta, params.p, chi=cal.chi)
    to = params.omega1 / UNITS[args.unit]
    true = profile(run.tau) * to
    measured = dem.rate / cal.scale_factor * to
    quad = dem.quadrature / cal.scale_factor * to
    err = measured - true
    # the filter's edges: leave a settling time of the low-pass at both ends out of the figures
    edge = 4.0 / dem.cutoff
    inner = (run.tau > edge) & (run.tau < run.tau[-1] - edge)
    rows = np.linspace(0, len(run.tau) - 1, args.rows).astype(int)
    summary = {
        "params_source": params_source(args), "model": args.model, "profile": profile.to_dict(),
        "unit": args.unit, "duration_s": float(run.t[-1]),
        "scale_factor_rad_per_unit": cal.scale_factor * UNITS[args.unit] / params.omega1,
        "demodulation_phase_rad": cal.chi,
        "rms_error": float(np.sqrt(np.mean(err[inner] ** 2))) if inner.any() else None,
        "max_error": float(np.abs(err[inner]).max()) if inner.any() else None,
        "recording": str(recording[0]) if recording else None,
        "agc_time_s": args.agc_time,
        "f0_end": float(loop.f0[-1]) if loop is not None and len(loop.f0) else None,
        "f0_start": float(params.f0),
        "samples": {"t": run.t[rows].tolist(), "true": true[rows].tolist(), "rate": measured[rows].tolist(),
                    "quadrature": quad[rows].tolist()},
    }
    if args.figure:
        _figure_sensor(args.figure, run, true, measured, quad, dem, args.unit)
    if args.rrd:
        from gyroviz.core.sensor import sensor_trace
        from gyroviz.core.slowflow import slow_flow
        from gyroviz.files import replacing
        from gyroviz.viewer.sensor_view import save_sensor_view

        trace = sensor_trace(dem, cal, run.samples_per_period)
        envelope = _open_loop_flow(lambda: slow_flow(params, tau=trace.tau, rate=profile), loop)
        with replacing(args.rrd) as part:
            save_sensor_view(str(part), run, trace, unit=args.unit,
                             slow_flow_a2=envelope.a2 if envelope is not None else None)
    if args.json:
        print_json(summary)
        return 0
    print(f"gyroviz sensor: {summary['params_source']}, {args.model} model, {profile!r}, {run.t[-1]:.4g} s")
    if loop is not None:
        print(f"amplitude loop on f0 ({args.agc_time:g} s, once per drive period): f0 {params.f0:.6g} -> "
              f"{summary['f0_end']:.6g} (drive amplitude held at {loop.a1_ref:.5g} rad)")
    print(f"scale factor {summary['scale_factor_rad_per_unit']:.5g} rad of theta per {args.unit}; "
          f"error rms {summary['rms_error']:.4g}, max {summary['max_error']:.4g} {args.unit} "
          f"(low-pass edges of {edge / params.omega1:.3g} s left out)")
    print(f"{'t [s]':>12} {'true':>12} {'rate':>12} {'error':>12} {'quadrature':>12}   [{args.unit}]")
    for k in rows:
        print(f"{run.t[k]:12.5g} {true[k]:12.5g} {measured[k]:12.5g} {err[k]:12.4g} {quad[k]:12.4g}")
    if recording:
        print(f"  recorded {recording[0]} ({recording[0].stat().st_size / 1e6:.1f} MB); "
              f"gyroviz view {recording[0]} shows it")
    return 0


def _simulate_recorded(args, params, settings, profile, cal, loop=None):
    """The run recorded while it is simulated (or, with the amplitude loop `loop`, after), with
    its demodulated output and the slow flow under the same profile; returns (run, (path, demodulated))."""
    from gyroviz.core.demod import demodulate
    from gyroviz.core.sensor import sensor_trace
    from gyroviz.core.simulate import check_fits_in_memory, simulate
    from gyroviz.core.slowflow import slow_flow
    from gyroviz.recording import Recorder

    recorder = Recorder(args.out, args.name, params=params, preset=args.preset, solver=settings, rate=profile,
                        config={"command": "sensor", "preset": args.preset, "config": args.config, "set": args.sets,
                                "rate": args.rate, "rate_table": args.rate_table, "unit": args.unit,
                                "agc_time_s": args.agc_time})
    check_fits_in_memory(params, settings)  # before the recording's file is created
    with recorder:
        if loop is None:
            run = simulate(params, settings=settings, rate=profile, callback=recorder.on_samples)
        else:  # the loop's run, recorded whole
            run = loop.run
            recorder.on_samples(0, len(run), run.tau, np.stack([run.phi, run.dphi, run.theta, run.dtheta]))
        dem = demodulate(run.tau, run.phi, run.theta, params.p, chi=cal.chi)
        trace = sensor_trace(dem, cal, run.samples_per_period)
        # on the slow flow's own grid, as `simulate --record` stores it (the viewer's checks expect that)
        envelope = _open_loop_flow(lambda: slow_flow(params, float(run.tau[-1]), rate=profile), loop)
        path = recorder.finish(run, envelope, sensor=trace)
    return run, (path, dem)


def _open_loop_flow(flow, loop):
    """The slow flow beside the run, or None: with the amplitude loop (the slow flow here holds
    f0 fixed, so it would not be the run's), or when it cannot be integrated (the run is kept)."""
    if loop is not None:
        return None
    try:
        return flow()
    except GyrovizError:
        return None


@contextlib.contextmanager
def _figure_file(path, nrows: int = 1, **subplots: Any) -> Iterator[Any]:
    """The axes of a new matplotlib figure (Agg: no display needed) of `nrows` rows, written to
    `path` at 100 dpi when the block ends without an error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, 1, **subplots)
    try:
        yield axes
        fig.tight_layout()
        fig.savefig(path, dpi=100)
    finally:
        plt.close(fig)


def _figure_sensor(path, run, true, measured, quad, dem, unit) -> None:
    with _figure_file(path, 3, figsize=(10, 8), sharex=True) as axes:
        t = run.t
        axes[0].plot(t, true, "k", lw=2, label="true rate")
        axes[0].plot(t, measured, "C0", lw=1.2, label="demodulated rate")
        axes[0].plot(t, quad, "C2", lw=1, label="quadrature")
        axes[0].set_ylabel(unit)
        axes[0].legend(loc="best")
        axes[1].plot(t, measured - true, "C3")
        axes[1].set_ylabel(f"error [{unit}]")
        axes[2].plot(t, run.theta, "C1", lw=0.3, label="theta")
        axes[2].plot(t, dem.a2, "k", lw=1, label="envelope")
        axes[2].set_ylabel("theta [rad]")
        axes[2].set_xlabel("t [s]")
        axes[2].legend(loc="best")


def run_scale_factor(args) -> int:
    from gyroviz.core import sensor

    params = params_from_args(args)
    if not 5 <= args.points <= 2001:
        raise ParameterError(f"--points {args.points} is not allowed: 5 to 2001")
    R = _full_scale(args, params)
    sf = sensor.scale_factor(params, R, n=args.points, agc=args.agc)
    u = args.unit
    sf_unit = sf.calibration.scale_factor * UNITS[u] / params.omega1
    fs = _to_unit(args, params, np.array(sf.full_scale))
    out = {
        "params_source": params_source(args), "unit": u, "agc": args.agc,
        "scale_factor_rad_per_unit": sf_unit, "nonlinearity": sf.nonlinearity,
        "full_scale": fs.tolist(),
        "rate": _to_unit(args, params, sf.omega_z).tolist(),
        "output": sf.output.tolist(), "output_back": sf.output_back.tolist(),
        "reading": (sf.output / sf.calibration.scale_factor * params.omega1 / UNITS[u]).tolist(),
        "quadrature": sf.quadrature.tolist(), "a1": sf.a1.tolist(), "f0": sf.f0.tolist(),
        "escaped": sf.escaped.tolist(), "multivalued": sf.multivalued.tolist(),
    }
    if args.figure:
        _figure_scale_factor(args.figure, params, args, sf)
    if args.json:
        print_json(out)
        return 0
    print(f"gyroviz scale-factor: {out['params_source']}{', amplitude control on f0' if args.agc else ''}")
    print(f"scale factor {sf_unit:.5g} rad of theta per {u} at zero rate; full-scale range "
          f"{fs[0]:.4g} .. {fs[1]:.4g} {u}; nonlinearity {100 * sf.nonlinearity:.3g} % of the largest output there")
    print(f"{'rate':>12} {'output [rad]':>14} {'reading':>12} {'a1 [rad]':>11} {'f0':>11}  note")
    for i, w in enumerate(out["rate"]):
        note = "escaped" if sf.escaped[i] else ("multi-valued" if sf.multivalued[i] else "")
        print(f"{w:12.5g} {sf.output[i]:14.6g} {out['reading'][i]:12.5g} {sf.a1[i]:11.5g} {sf.f0[i]:11.4g}  {note}")
    return 0


def _figure_scale_factor(path, params, args, sf) -> None:
    from gyroviz.core import sensor

    other = sensor.scale_factor(params, float(np.max(np.abs(sf.omega_z))), n=sf.omega_z.size, agc=not sf.agc)
    with _figure_file(path, figsize=(8, 5)) as ax:
        rate = _to_unit(args, params, sf.omega_z)
        for res, label in ((sf, "amplitude control" if sf.agc else "open-loop drive"),
                           (other, "amplitude control" if other.agc else "open-loop drive")):
            ax.plot(rate, res.output, label=label)
        ax.plot(rate, sf.calibration.scale_factor * sf.omega_z, "k--", lw=1, label="linear (zero-rate slope)")
        ax.set_xlabel(f"rate [{args.unit}]")
        ax.set_ylabel("rate channel [rad of theta]")
        ax.legend()


def run_step(args) -> int:
    from gyroviz.core import sensor

    params = params_from_args(args)
    R = _full_scale(args, params)
    step = R / 3 if args.step is None else args.step * UNITS[args.unit] / params.omega1
    rise = None if args.rise is None else args.rise * params.omega1
    agc = None if args.agc_time is None else args.agc_time * params.omega1
    st = sensor.step_response(params, step, rise=rise, agc_time=agc)
    w1 = params.omega1
    out = {
        "params_source": params_source(args), "unit": args.unit,
        "step": float(step * w1 / UNITS[args.unit]), "rise_s_of_step": st.profile.values["rise"] / w1,
        "rise_time_s": st.rise_time / w1, "overshoot": st.overshoot, "settling_time_s": st.settling_time / w1,
        "ringing_hz": st.ringing * w1 / (2 * math.pi), "beat_hz": st.beat * w1 / (2 * math.pi),
        "final_output_rad": st.final, "agc_time_s": args.agc_time,
    }
    if args.figure:
        with _figure_file(args.figure, figsize=(8, 4.5)) as ax:
            ax.plot(st.tau / w1, st.output / st.calibration.scale_factor * w1 / UNITS[args.unit], label="output")
            ax.plot(st.tau / w1, st.profile(st.tau) * w1 / UNITS[args.unit], "k--", label="true rate")
            ax.set_xlabel("t [s]")
            ax.set_ylabel(args.unit)
            ax.legend()
    if args.json:
        print_json(out)
        return 0
    loop = "" if args.agc_time is None else f", amplitude loop on f0 ({args.agc_time:g} s)"
    print(f"gyroviz step-response: {out['params_source']}, step to {out['step']:.4g} {args.unit} "
          f"(rise {out['rise_s_of_step']:.3g} s){loop}")
    for key, label, unit in (("rise_time_s", "rise time 10-90 %", "s"), ("overshoot", "overshoot", ""),
                             ("settling_time_s", "settling (2 %)", "s"), ("ringing_hz", "ringing", "Hz"),
                             ("beat_hz", "beat (linearised slow flow)", "Hz")):
        v = out[key]
        text = f"{100 * v:.3g} %" if key == "overshoot" else f"{v:.4g} {unit}"
        print(f"  {label:<28} {text}")
    return 0


def run_bandwidth(args) -> int:
    from gyroviz.core import sensor

    params = params_from_args(args)
    bias = args.bias * UNITS[args.unit] / params.omega1
    bw = sensor.bandwidth(params, bias=bias)
    w1 = params.omega1
    hz = bw.frequency_hz(w1)
    out = {
        "params_source": params_source(args), "bias": args.bias, "unit": args.unit,
        "f_3db_hz": bw.nu_3db * w1 / (2 * math.pi), "f_mechanical_hz": bw.nu_mechanical * w1 / (2 * math.pi),
        "frequency_hz": hz.tolist(), "gain_db": (20 * np.log10(bw.gain)).tolist(), "phase_deg": bw.phase_deg.tolist(),
    }
    if args.figure:
        with _figure_file(args.figure, 2, figsize=(8, 6), sharex=True) as (a, b):
            a.semilogx(hz, out["gain_db"])
            a.axhline(-3, color="k", lw=0.5)
            a.axvline(out["f_mechanical_hz"], color="C3", ls="--", lw=1, label="mechanical estimate")
            a.set_ylabel("gain [dB]")
            a.legend()
            b.semilogx(hz, bw.phase_deg)
            b.set_ylabel("phase [deg]")
            b.set_xlabel("rate frequency [Hz]")
    if args.json:
        print_json(out)
        return 0
    print(f"gyroviz bandwidth: {out['params_source']}, about {args.bias:g} {args.unit}")
    print(f"  -3 dB at {out['f_3db_hz']:.4g} Hz; mechanical estimate {out['f_mechanical_hz']:.4g} Hz")
    print(f"{'f [Hz]':>12} {'gain [dB]':>10} {'phase [deg]':>12}")
    for k in np.linspace(0, len(hz) - 1, 13).astype(int):
        print(f"{hz[k]:12.4g} {out['gain_db'][k]:10.3f} {bw.phase_deg[k]:12.2f}")
    return 0
