"""The `gyroviz` command: a thin dispatcher over one module per subcommand.

Each module in `COMMANDS` defines ``register(subparsers)``, which adds its parser(s) and sets
``func(args) -> int`` as the default. Errors of the GyrovizError family become one line on
stderr and a non-zero exit, never a traceback.

Only the module of the command being run is imported: the others are listed in
``gyroviz --help`` from `SUMMARIES`, so that the help and light commands start without
loading numba, trimesh or Rerun. A module in `COMMANDS` without a `SUMMARIES` entry is
imported for every command (correct, only slower to start).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import threading
from collections.abc import Sequence
from importlib import import_module
from importlib.util import find_spec
from typing import NoReturn

from gyroviz.errors import GyrovizError

# argparse (before 3.14) takes "-1e-4" for an option, since its negative-number pattern has no
# exponent; with this one every numeric option takes a value such as `--sigma-min -1e-4`.
NEGATIVE_NUMBER = re.compile(r"^-(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?$")

COMMANDS = ("simulate", "presets", "response", "sweep", "figures", "mesh", "device",
            "run", "view", "snapshot", "replay", "compare", "list", "recover", "clean", "export",
            "movie", "study", "sensor")


# module -> the (command, help) pairs its `register` adds, as `gyroviz --help` lists them;
# tests/test_core_cli.py checks each against the module's own parser.
SUMMARIES: dict[str, tuple[tuple[str, str], ...]] = {
    "simulate": (("simulate", "integrate the equations of motion; print the steady state"),),
    "presets": (("presets", "list the presets and their values"),),
    "response": (("response", "steady-state amplitudes vs detuning, with stability and folds"),),
    "sweep": (("sweep", "quasi-static sweep of sigma up and/or down (hysteresis, jumps)"),),
    "figures": (("figures", "write the paper's Figs. 3-5 (PNG and SVG; needs matplotlib)"),),
    "mesh": (("mesh", "write the device meshes (GLB) of a geometry"),),
    "device": (("device", "mass properties, stiffness and nondimensional parameters of a geometry"),),
    "run": (("run", "simulate, record and show a run in the Rerun viewer (the main job)"),),
    "view": (("view", "open a saved .rrd, or a recording (.mcap) drawn for the viewer, in Rerun"),),
    "snapshot": (("snapshot", "screenshot a saved .rrd in a headless Rerun viewer"),),
    "replay": (("replay", "show a recorded run (MCAP) in the Rerun viewer, without simulating"),),
    "compare": (("compare", "compare two or more recordings: overlay, differences, parameter diff"),),
    "list": (("list", "list the MCAP recordings in a folder (default recordings/)"),),
    "recover": (("recover", "rebuild a recording from the .mcap.part of a killed run"),),
    "clean": (("clean", "free disk space: remove old, surplus or incomplete recordings (dry run unless --yes)"),),
    "export": (("export", "write a recording's samples as CSV, Parquet or NumPy .npz"),),
    "study": (("study", "maps over 1-3 parameters: steady states, transients, basins (Dask, Zarr)"),),
    "movie": (("movie", "write an MP4 (and GIF) of a run: 3D device and envelopes with a moving cursor"),),
    "sensor": (("sensor", "run a rate profile; demodulated rate and quadrature against the true rate"),
               ("scale-factor", "steady output vs rate: scale factor, nonlinearity, full-scale range"),
               ("step-response", "rise time, overshoot, settling and ringing after a rate step"),
               ("bandwidth", "gain and phase vs rate frequency; -3 dB point; mechanical estimate")),
}


# Commands that integrate the equations of motion: their compiled integrator is loaded from
# numba's cache (or compiled) on a helper thread while the command loads everything else.
INTEGRATING = ("simulate", "run")


def _prepare_integrator(args: argparse.Namespace) -> None:
    model = getattr(args, "model", None)
    if args.command not in INTEGRATING or model not in ("cubic", "exact"):
        return

    def load() -> None:
        try:
            from gyroviz.core import dop853
            from gyroviz.core.equations import MODELS

            dop853.prepare_in_background(MODELS[model])
        except Exception:
            pass

    threading.Thread(target=load, name="gyroviz-prepare", daemon=True).start()


def command_word(argv: Sequence[str]) -> str | None:
    """The subcommand named in `argv`: its first word that is not an option (the top-level
    options, --help and --version, take no value)."""
    return next((a for a in argv if not a.startswith("-")), None)


class CommandParser(argparse.ArgumentParser):
    """The top-level parser; `commands` maps each command name to its own parser, so an error
    is reported with that command's usage."""

    commands: dict[str, argparse.ArgumentParser]


def build_parser(argv: Sequence[str] | None = None) -> CommandParser:
    """The parser of the command line `argv`: the named command's module is imported and
    registers its real parser, the other commands are stubs for the help listing.
    Without `argv`, every command module is imported (the complete parser)."""
    from gyroviz import __version__

    parser = CommandParser(
        prog="gyroviz",
        description="Nonlinear dynamics of a gimbal MEMS vibratory gyroscope: simulate, analyse, "
                    "view in Rerun, record to MCAP.")
    parser.add_argument("--version", action="version", version=f"gyroviz {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = command_word(argv) if argv is not None else None
    for name in COMMANDS:
        summary = SUMMARIES.get(name)
        if argv is not None and summary and all(command != wanted for command, _ in summary):
            for command, text in summary:
                sub.add_parser(command, help=text, add_help=False)
            continue
        module = f"gyroviz.cli.{name}_cmd"
        if find_spec(module) is not None:
            import_module(module).register(sub)
    for p in (parser, *sub.choices.values()):
        p._negative_number_matcher = NEGATIVE_NUMBER
    parser.commands = dict(sub.choices)
    return parser


def main(argv: list[str] | None = None) -> int:
    program = argv is None  # the process itself (the `gyroviz` script, python -m gyroviz), not a caller
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args, extra = parser.parse_known_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    if extra:  # report it with the subcommand's usage, and point parameters to --set
        from gyroviz.core.params import PARAM_NAMES

        name = extra[0].lstrip("-").split("=")[0].replace("-", "_")
        hint = f"; parameters are set with --set {name}=VALUE" if name in PARAM_NAMES else ""
        parser.commands[args.command].error(
            f"unrecognized arguments: {' '.join(extra)}{hint}")
    from gyroviz.core import jit_notice

    jit_notice.install()
    _prepare_integrator(args)
    # SIGTERM (kill, timeout) unwinds like Ctrl-C, so `finally` blocks stop child viewers
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    failed = False
    try:
        code = int(args.func(args) or 0)
    except GyrovizError as exc:
        failed = True  # bad input is one line: no compile report after it
        print(f"gyroviz {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"gyroviz {args.command}: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:
        if exc.code == 143:
            print(f"gyroviz {args.command}: terminated (SIGTERM)", file=sys.stderr)
        raise
    except BrokenPipeError:  # e.g. `gyroviz list | head`: quiet, as the Python docs advise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    finally:
        if not failed:
            jit_notice.report()
    if program and getattr(args, "quick_exit", False):
        quick_exit(code)
    return code


def quick_exit(code: int) -> NoReturn:
    """End the process at once with `code`: the atexit handlers run and stdout and stderr are
    flushed, but the interpreter's teardown, which frees every object of every module (about
    half a second once rerun, pyarrow, pandas and numba are loaded), is skipped. For commands
    that have closed every file they wrote and leave no thread behind (they opt in with
    ``set_defaults(quick_exit=True)``)."""
    import atexit

    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
