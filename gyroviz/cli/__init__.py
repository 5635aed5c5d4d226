"""The `gyroviz` command: a thin dispatcher over one module per subcommand.

Each module in `COMMANDS` defines ``register(subparsers)``, which adds its parser(s) and sets
``func(args) -> int`` as the default. Errors of the GyrovizError family become one line on
stderr and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
from importlib import import_module
from importlib.util import find_spec

from gyroviz.errors import GyrovizError

# argparse (before 3.14) takes "-1e-4" for an option, since its negative-number pattern has no
# exponent; with this one every numeric option takes a value such as `--sigma-min -1e-4`.
NEGATIVE_NUMBER = re.compile(r"^-(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?$")

COMMANDS = ("simulate", "presets", "response", "sweep", "figures", "mesh", "device",
            "run", "view", "snapshot", "replay", "compare", "listing", "recover", "clean", "export",
            "movie", "study")


def build_parser() -> argparse.ArgumentParser:
    from gyroviz import __version__

    parser = argparse.ArgumentParser(
        prog="gyroviz",
        description="Nonlinear dynamics of a gimbal MEMS vibratory gyroscope: simulate, analyse, "
                    "view in Rerun, record to MCAP.")
    parser.add_argument("--version", action="version", version=f"gyroviz {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = f"gyroviz.cli.{name}_cmd"
        if find_spec(module) is not None:
            import_module(module).register(sub)
    for p in (parser, *sub.choices.values()):
        p._negative_number_matcher = NEGATIVE_NUMBER
    parser.commands = sub.choices  # name -> subcommand parser, for errors in its own usage
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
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
    # SIGTERM (kill, timeout) unwinds like Ctrl-C, so `finally` blocks stop child viewers
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        return int(args.func(args) or 0)
    except GyrovizError as exc:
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


if __name__ == "__main__":
    sys.exit(main())
