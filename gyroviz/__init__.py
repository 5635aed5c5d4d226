"""gyroviz: nonlinear dynamics of a gimbal MEMS vibratory gyroscope, made visible.

The public API. Heavy layers (Rerun viewer, MCAP recorder, trimesh geometry) load on first use.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from gyroviz.core.params import Device, Params
from gyroviz.core.steady import SteadyState
from gyroviz.errors import GyrovizError, ParameterError, RecordingError, SimulationError
from gyroviz.presets import PRESETS, preset

__version__ = "0.1.0"

# name -> module that defines it, imported lazily
_LAZY = {
    "simulate": "gyroviz.core.simulate",  # numba: not for `gyroviz --help`
    "Run": "gyroviz.core.simulate",
    "SolverStats": "gyroviz.core.simulate",
    "slow_flow": "gyroviz.core.slowflow",
    "Envelope": "gyroviz.core.slowflow",
    "frequency_response": "gyroviz.core.response",
    "Branches": "gyroviz.core.response",
    "sweep": "gyroviz.core.sweep",
    "Sweep": "gyroviz.core.sweep",
    "analytic_solution": "gyroviz.core.analytic",
    "residuals": "gyroviz.core.analytic",
    "load": "gyroviz.recording",
    "explore": "gyroviz.explorer",  # ipywidgets and rerun-notebook: the `notebook` extra
    "Explorer": "gyroviz.explorer",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gyroviz' has no attribute {name!r}")


__all__ = [
    "Device", "Params", "Run", "SolverStats", "SteadyState", "simulate", "preset", "PRESETS",
    "GyrovizError", "ParameterError", "RecordingError", "SimulationError", *_LAZY,
]
