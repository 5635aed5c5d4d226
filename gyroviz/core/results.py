"""`AmplitudePhase`: the common base of the amplitude and phase results.

`Curve`, `Branches` and `Sweep` hold the first-harmonic response over the detuning sigma,
`Envelope` and `HarmonicEnvelope` over the time tau. Each is a frozen dataclass of arrays, one
entry per point, and inherits from this base three ways to use it:

- ``records()``: one dict per point, for a table or JSON lines;
- ``to_dict()``: the columns as lists and the scalar settings, JSON-ready (nan is null);
- ``plot(ax=None)``: the amplitudes a1 (phi, drive) and a2 (theta, sense) on matplotlib axes,
  matplotlib being imported only then.

Keys are spelled out where the paper's symbols differ by case only: the phase lag behind the
drive Psi_k (phi ~ a1 cos(p tau - Psi1)) is ``phase_lag1``, ``phase_lag2``; the phase of eq. (25)
psi_k = sigma tau - Psi_k (phi ~ a1 cos(tau + psi1)), held by `Envelope` only, is ``phase1``,
``phase2``.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any, ClassVar

import numpy as np

from gyroviz.core.jsonable import jsonable

#: attribute -> key in records() and to_dict(); attributes not listed keep their name
KEYS: dict[str, str] = {"Psi1": "phase_lag1", "Psi2": "phase_lag2"}

#: the drive and sense colours of the plots (gyroviz.palette's gimbal and plate)
_COLORS = {"a1": "#4678be", "a2": "#eb7d1e"}
_LABELS = {"sigma": "detuning σ", "tau": "τ"}


class AmplitudePhase:
    """Base of the amplitude/phase results; see the module docstring.

    Subclasses name their per-point arrays in `COLUMNS` (the first is the abscissa) and the
    scalar settings that `to_dict` carries in `SETTINGS`.
    """

    COLUMNS: ClassVar[tuple[str, ...]] = ()
    SETTINGS: ClassVar[tuple[str, ...]] = ()

    def __len__(self) -> int:
        return len(getattr(self, self.COLUMNS[0]))

    def columns(self) -> dict[str, np.ndarray]:
        """Key -> array of the per-point columns, in `COLUMNS` order."""
        return {KEYS.get(name, name): np.asarray(getattr(self, name)) for name in self.COLUMNS}

    def records(self) -> list[dict[str, Any]]:
        """One dict per point: the `COLUMNS` under their keys (Psi_k as ``phase_lag_k``), as
        Python floats, ints and bools."""
        cols = {k: v.tolist() for k, v in self.columns().items()}
        return [dict(zip(cols, row)) for row in zip(*cols.values())]

    def to_dict(self) -> dict[str, Any]:
        """``{"kind": class name, **columns as lists, **settings}``, JSON-ready: nan and inf
        are null; `params`, if any, as its own `to_dict`."""
        out: dict[str, Any] = {"kind": type(self).__name__}
        out.update(self.columns())
        names = {f.name for f in fields(self)}  # type: ignore[arg-type]  # every subclass is a dataclass
        for name in self.SETTINGS:
            out[KEYS.get(name, name)] = getattr(self, name)
        if "params" in names and getattr(self, "params", None) is not None:
            out["params"] = self.params.to_dict()  # type: ignore[attr-defined]
        return jsonable(out)

    def plot(self, ax: Any = None, **line_kw: Any) -> Any:
        """Draw a1 and a2 against the abscissa (sigma or tau) on `ax` (new axes if None).

        Returns the axes. Keyword arguments go to matplotlib's ``plot``.
        """
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots()
        x_name = self.COLUMNS[0]
        x = np.asarray(getattr(self, x_name))
        for name, label in (("a1", "a1 (φ, drive)"), ("a2", "a2 (θ, sense)")):
            self._draw(ax, x, np.asarray(getattr(self, name)), label=label, color=_COLORS[name], **line_kw)
        ax.set_xlabel(_LABELS.get(x_name, x_name))
        ax.set_ylabel("amplitude [rad]")
        ax.legend(loc="best", fontsize="small")
        return ax

    def _draw(self, ax: Any, x: np.ndarray, y: np.ndarray, **kw: Any) -> None:
        """One amplitude series: a line (points of a sweep or a set of branches override)."""
        ax.plot(x, y, **kw)
