"""`SolverSettings`: what a simulation is asked to do, checked once, carried by the `Run`.

The same object goes from the command line to `simulate`, to the recorder (which stores it
as the ``solver.*`` metadata) and back with the `Run`, so every layer reads the settings
the run was made with instead of a dictionary rebuilt at each step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyroviz.errors import ParameterError

MODELS = ("cubic", "exact")
MIN_SAMPLES_PER_PERIOD = 4   # below this the 7th-order dense output cannot show a period
MIN_RTOL = 1e-15             # a few ulps of a double: the step control cannot ask for less


def check_samples_per_period(value) -> int:
    """`value` as samples per drive period: an integer >= 4, else `ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < MIN_SAMPLES_PER_PERIOD:
        raise ParameterError(f"samples_per_period={value!r} is not allowed: an integer >= {MIN_SAMPLES_PER_PERIOD}")
    return int(value)


@dataclass(frozen=True)
class SolverSettings:
    """The settings of one simulation, validated when made.

    Attributes
    ----------
    tau_end : float
        End of the run in dimensionless time (> 0); the last sample is the last grid point
        not after it.
    model : {"cubic", "exact"}
        The equations integrated.
    samples_per_period : int
        Output samples per drive period (>= 4).
    rtol, atol : float
        Local error tolerances of the DOP853 step control: 1e-15 <= rtol < 1, 0 < atol < 1.

    Raises
    ------
    ParameterError
        On making one with a value outside those ranges (one line naming it).
    """

    tau_end: float
    model: str = "cubic"
    samples_per_period: int = 32
    rtol: float = 1e-10
    atol: float = 1e-14

    def __post_init__(self) -> None:
        tau_end, rtol, atol = self.tau_end, self.rtol, self.atol
        if self.model not in MODELS:
            raise ParameterError(f"model={self.model!r} is not allowed; allowed: {', '.join(MODELS)}")
        if isinstance(tau_end, bool) or not isinstance(tau_end, (int, float, np.floating, np.integer)) \
                or not math.isfinite(tau_end) or tau_end <= 0:
            raise ParameterError(f"tau_end={tau_end!r} is not allowed: the end time must be a finite number > 0")
        spp = check_samples_per_period(self.samples_per_period)
        if isinstance(rtol, bool) or not (isinstance(rtol, (int, float, np.floating)) and MIN_RTOL <= rtol < 1):
            raise ParameterError(f"rtol={rtol!r} is not allowed: {MIN_RTOL:g} <= rtol < 1")
        if isinstance(atol, bool) or not (isinstance(atol, (int, float, np.floating)) and 0 < atol < 1):
            raise ParameterError(f"atol={atol!r} is not allowed: 0 < atol < 1")
        for name, value in (("tau_end", float(tau_end)), ("samples_per_period", spp), ("rtol", float(rtol)),
                            ("atol", float(atol))):
            object.__setattr__(self, name, value)  # plain Python numbers: stored reprs read back exactly

    def dtau(self, drive_period: float) -> float:
        """The output spacing in tau for a drive period `drive_period`."""
        return drive_period / self.samples_per_period

    def samples(self, drive_period: float) -> int:
        """Output samples of the run (from tau = 0 to the last grid point not after tau_end)."""
        return math.floor(self.tau_end / self.dtau(drive_period) * (1 + 1e-12)) + 1

    def record(self) -> dict[str, float | int]:
        """The settings a recording stores as ``solver.*`` (the model is stored on its own)."""
        return {"tau_end": self.tau_end, "samples_per_period": self.samples_per_period, "rtol": self.rtol,
                "atol": self.atol}
