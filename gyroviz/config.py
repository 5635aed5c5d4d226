"""Parameters from a preset, then a TOML file, then KEY=VALUE overrides, in that order."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from gyroviz.core.params import PARAM_NAMES, Params, parse_value
from gyroviz.errors import ParameterError
from gyroviz.presets import get_preset
from gyroviz.tomlfile import read_toml


def load_toml(path: str | Path) -> dict[str, float]:
    """Flat `key = number` pairs of a parameter file (an optional [params] table is read too)."""
    data = read_toml(path)
    if isinstance(data.get("params"), dict):
        data = {**{k: v for k, v in data.items() if k != "params"}, **data["params"]}
    values = {}
    for key, value in data.items():
        if key not in PARAM_NAMES:
            raise ParameterError(f"unknown parameter {key!r} in {str(path)!r}; allowed: {', '.join(PARAM_NAMES)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{key}={value!r} in {str(path)!r} is not a number; a finite real number is allowed")
        values[key] = parse_value(key, str(value))
    return values


def parse_sets(items: Iterable[str]) -> dict[str, float]:
    """`["c1=2e-5", ...]` as a dict, refusing unknown keys and non-numbers."""
    values = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"--set {item!r} is not KEY=VALUE; keys allowed: {', '.join(PARAM_NAMES)}")
        if key not in PARAM_NAMES:
            raise ParameterError(f"unknown parameter {key!r} in --set; allowed: {', '.join(PARAM_NAMES)}")
        values[key] = parse_value(key, text.strip())
    return values


def resolve_params(preset: str = "paper", config: str | Path | None = None,
                   sets: Iterable[str] = ()) -> Params:
    """Params of `preset`, updated by the TOML file `config`, then by the `sets` overrides."""
    params = get_preset(preset).params
    changes = load_toml(config) if config is not None else {}
    changes.update(parse_sets(sets))
    return params.replace(**changes) if changes else params
