"""The `gyroviz` command: a thin dispatcher over one module per subcommand.

Each module in `COMMANDS` defines ``register(subparsers)``, which adds its parser(s) and sets
``func(args) -> int`` as the default. Errors of the GyrovizError family become one line on
stderr and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import argparse
import re
import sys
from importlib import import_module
from importlib.util import find_spec

from gyroviz.errors import GyrovizError

# argparse (before 3.14) takes "-1e-4" for an option, since its negative-number pattern has no
# exponent; with this one every numeric option takes a value such as `--sigma-min -1e-4`.
NEGATIVE_NUMBER = re.compile(r"^-(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?$")

COMMANDS = ("simulate", "presets", "response", "sweep", "figures", "mesh", "device",
            "run", "view", "snapshot", "replay", "compare", "listing", "recover")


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
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except GyrovizError as exc:
        print(f"gyroviz {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"gyroviz {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
