"""Options shared by subcommands: parameters (preset, config, --set) and solver settings."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from gyroviz.config import load_toml, resolve_params
from gyroviz.core.params import PARAM_NAMES, Params
from gyroviz.presets import PRESETS, default_tau_end, get_preset


def add_param_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("parameters (applied in this order)")
    g.add_argument("--preset", default="paper", metavar="NAME",
                   help=f"named parameter set: {', '.join(PRESETS)} (default: paper)")
    g.add_argument("--config", metavar="FILE", help="TOML file of KEY = VALUE parameters")
    g.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter, e.g. --set c1=2.2e-5 (repeatable)")


def add_solver_args(parser: argparse.ArgumentParser, *, models=("cubic", "exact"), default_model="cubic") -> None:
    g = parser.add_argument_group("solver")
    g.add_argument("--model", default=default_model, choices=models,
                   help=f"equations of motion (default: {default_model})")
    g.add_argument("--tau-end", type=float, default=None, metavar="T",
                   help="end of the run in dimensionless time (default: the preset's)")
    g.add_argument("--samples-per-period", type=int, default=32, metavar="N",
                   help="output samples per drive period (default: 32)")
    g.add_argument("--rtol", type=float, default=1e-10, help="relative tolerance (default: 1e-10)")
    g.add_argument("--atol", type=float, default=1e-14, help="absolute tolerance (default: 1e-14)")


def params_from_args(args: argparse.Namespace) -> Params:
    return resolve_params(args.preset, args.config, args.sets)


def tau_end_from_args(args: argparse.Namespace) -> float:
    """--tau-end, else the preset's run length, else (parameters from a config file) ten
    damping times of those parameters: a preset's length fits the preset's parameters only."""
    if args.tau_end is not None:
        return args.tau_end
    fallback = get_preset(args.preset).tau_end
    if getattr(args, "config", None):
        return default_tau_end(params_from_args(args), fallback)
    return fallback


def params_source(args: argparse.Namespace) -> str:
    """Where the parameters came from, as the summaries print it."""
    text = f"preset {args.preset}"
    if getattr(args, "config", None):
        complete = set(load_toml(args.config)) >= set(PARAM_NAMES)   # e.g. written by `device --params-out`
        text = f"config {args.config}" + ("" if complete else f" (over preset {args.preset})")
    if getattr(args, "sets", None):
        text += " with " + ", ".join(args.sets)
    return text


def jsonable(value: Any) -> Any:
    """Floats that JSON can carry: nan and inf become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if hasattr(value, "item"):
        return jsonable(value.item())
    return value


def print_json(obj: Any) -> None:
    json.dump(jsonable(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")
