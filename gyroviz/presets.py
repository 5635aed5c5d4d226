"""Named parameter sets: the paper's cases, a beating demo and the modelled device."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from gyroviz.core.params import Params
from gyroviz.errors import ParameterError


@dataclass(frozen=True)
class Preset:
    """A named parameter set and the run length that shows it (`tau_end`)."""

    name: str
    description: str
    make: Callable[[], Params]
    tau_end: float
    #: the rated input range of a sensor preset, ± this many °/s (None: not a sensor preset)
    full_scale_dps: float | None = None

    @property
    def params(self) -> Params:
        return self.make()


def _paper(**changes: float) -> Callable[[], Params]:
    return lambda: Params().replace(**changes)


def _device() -> Params:
    from gyroviz.device_cache import device_params  # trimesh only when the geometry changed

    return device_params()


def _sensor() -> Params:
    # the same device at rest: the input rate comes from a rate profile
    return _device().replace(omega_z=0.0)


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("paper", "Sec. 5 of the paper: c1 = c2 = 3.98e-5, from rest (Figs. 3-4)", _paper(), 4.0e5),
        Preset("paper-small-damping", "Fig. 5, grey line: c1 = c2 = 2.2e-5 (multi-valued response)",
               _paper(c1=2.2e-5, c2=2.2e-5), 6.0e5),
        Preset("paper-large-damping", "Fig. 5, black line: c1 = c2 = 4.0e-5 (unique response)",
               _paper(c1=4.0e-5, c2=4.0e-5), 4.0e5),
        # Free decay from a drive-mode deflection: with c << omega_z the energy swings between
        # drive and sense at the beat period 2 pi / omega_z several times before it dies out.
        Preset("beating", "free drive<->sense energy exchange: phi0 = 5e-3, f0 = 0, c1 = c2 = 4e-6",
               _paper(c1=4.0e-6, c2=4.0e-6, f0=0.0, phi0=5.0e-3), 6.0e5),
        Preset("device", "the modelled device of gyroviz.geometry (dimensions in docs/geometry.md)",
               _device, 1.2e5),
        Preset("sensor", "the modelled device as a rate sensor: f1 = f2 = 6.78 kHz, Q = 5000, "
               "rated +-300 deg/s; rates from a profile (gyroviz sensor)", _sensor, 1.2e5, 300.0),
    )
}


#: a word on values that would otherwise puzzle a reader of a parameter table
PARAM_NOTES: dict[str, str] = {
    "j1": "j1 = -1.6e-16 is the paper's value: the round-off of Iz - Ix - Iy, which is zero for a thin "
          "planar gimbal frame; j1 omega_z^2 ~ -7e-25 leaves the motion bit-identical to j1 = 0 "
          "(docs/equations.md §6)",
}


def default_tau_end(params: Params, fallback: float) -> float:
    """A run length for parameters that come with none (a config file): ten damping times
    2/c of the more lightly damped mode, so a run from rest settles; `fallback` if undamped."""
    c = min((c for c in (params.c1, params.c2) if c > 0), default=0.0)
    return 20.0 / c if c > 0 else fallback


def get_preset(name: str) -> Preset:
    try:
        return PRESETS[name]
    except KeyError:
        raise ParameterError(f"unknown preset {name!r}; allowed: {', '.join(PRESETS)}") from None


def preset(name: str) -> Params:
    """The `Params` of a named preset (see `PRESETS`)."""
    return get_preset(name).params
