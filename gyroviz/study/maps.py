"""Maps of study results (matplotlib): uniqueness, settling time, basins of attraction."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from gyroviz.core.study import CLASSES

INITIAL_FIRST = ("phi0", "dphi0")  # drawn horizontally in a basin map


def _damping_axis(ds) -> str | None:
    for name in ("c", "c1", "c2"):
        if name in ds.dims:
            return name
    return None


def critical_damping(ds) -> float | None:
    """The smallest grid damping from which on (it and every larger one) the response is unique
    over the whole resonance (no folds), or None without a damping and a sigma axis, or if even the
    largest damping is multi-valued; the critical damping lies between it and the grid value below."""
    c = _damping_axis(ds)
    if c is None or "sigma" not in ds.dims:
        return None
    if "n_folds" in ds:
        multi = (ds["n_folds"] > 0)
    else:
        multi = (ds["n_steady"] > 1).any("sigma")
    others = [d for d in multi.dims if d != c]
    if others:
        multi = multi.any(others)
    m = multi.sortby(c).values
    cs = np.sort(ds[c].values)
    if m[-1]:
        return None
    last_multi = np.flatnonzero(m)
    return float(cs[last_multi[-1] + 1]) if len(last_multi) else float(cs[0])


def multivalued_intervals(sigma: np.ndarray, n_steady: np.ndarray) -> list[tuple[float, float]]:
    """The sigma intervals (first, last grid point) where more than one steady state exists."""
    m = np.asarray(n_steady) > 1
    out = []
    i = 0
    while i < len(m):
        if m[i]:
            j = i
            while j + 1 < len(m) and m[j + 1]:
                j += 1
            out.append((float(sigma[i]), float(sigma[j])))
            i = j + 1
        else:
            i += 1
    return out


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if len(v) == 1:
        return np.array([v[0] * 0.9, v[0] * 1.1]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    if log:
        lv = np.log(v)
        mid = 0.5 * (lv[1:] + lv[:-1])
        return np.exp(np.concatenate([[2 * lv[0] - mid[0]], mid, [2 * lv[-1] - mid[-1]]]))
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _label(ds, name: str) -> str:
    return {"sigma": "detuning σ", "c": "damping c = c1 = c2", "phi0": "φ(0) (rad)",
            "theta0": "θ(0) (rad)", "dphi0": "φ'(0) (rad per τ)", "dtheta0": "θ'(0) (rad per τ)"}.get(name, name)


def _axes2(ds, var):
    dims = list(ds[var].dims)
    x = "sigma" if "sigma" in dims else dims[-1]
    y = next(d for d in dims if d != x)
    return x, y


def _mesh(ax, ds, var, x, y, **kw):
    logx = ds[x].attrs.get("scale") == "log"
    logy = ds[y].attrs.get("scale") == "log"
    z = ds[var].transpose(y, x).values
    m = ax.pcolormesh(_edges(ds[x].values, logx), _edges(ds[y].values, logy), z, shading="flat", **kw)
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(_label(ds, y))
    return m


def _title(ds, text):
    return f"{text}\n{ds.attrs.get('preset', '')}  ({ds.attrs.get('axes', '')})"


@contextlib.contextmanager
def _map_figure(path: Path, dpi: int, figsize: tuple[float, float]) -> Iterator[tuple[Any, Any]]:
    """(figure, axes) of one map (matplotlib's Agg: no display needed), written to `path` at
    `dpi` when the block ends without an error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    try:
        yield fig, ax
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)


def uniqueness_map(ds, path: Path, dpi: int = 110) -> Path:
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    x, y = _axes2(ds, "n_stable")
    nmax = max(int(ds["n_stable"].max()), 2)
    colours = ["#d62728", "#e8e8e8", "#6baed6", "#08519c", "#3f007d"][:nmax + 1]
    with _map_figure(path, dpi, (8, 5.2)) as (_fig, ax):
        _mesh(ax, ds, "n_stable", x, y, cmap=ListedColormap(colours),
              norm=BoundaryNorm(np.arange(-0.5, nmax + 1), nmax + 1))
        handles: list = [Patch(color=colours[0], label="0 stable: modulated (past a Hopf point)"),
                         Patch(color=colours[1], label="1 stable state")]
        handles += [Patch(color=colours[k], label=f"{k} stable states") for k in range(2, nmax + 1)]
        if "n_steady" in ds and x == "sigma":
            multi = (ds["n_steady"] > 1).transpose(y, x).astype(float).values
            ax.contour(ds[x].values, ds[y].values, multi, levels=[0.5], colors="k", linewidths=1.0)
            handles.append(Line2D([], [], color="k", lw=1, label="multi-valued region (between folds)"))
        cc = critical_damping(ds)
        if cc is not None and y in ("c", "c1", "c2"):
            ax.axhline(cc, color="#2ca02c", ls="--", lw=1.5)
            handles.append(Line2D([], [], color="#2ca02c", ls="--", label=f"unique from c = {cc:.3g}"))
        ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.9)
        ax.set_title(_title(ds, "Stable steady states of the slow flow"), fontsize=10)
    return path


def settling_map(ds, path: Path, dpi: int = 110) -> Path:
    from matplotlib.colors import LogNorm

    x, y = _axes2(ds, "settle_tau")
    with _map_figure(path, dpi, (8, 5.2)) as (fig, ax):
        st = ds["settle_tau"].where(ds["class"] == 0)
        v = st.values[np.isfinite(st.values)]
        norm = LogNorm(vmin=max(v.min(), 1.0), vmax=v.max()) if len(v) else None
        m = _mesh(ax, ds.assign(_st=st), "_st", x, y, cmap="viridis", norm=norm)
        fig.colorbar(m, ax=ax, label="settling time τ (within 1 % of the end amplitudes)")
        cls = ds["class"].transpose(y, x).values
        X, Y = np.meshgrid(ds[x].values, ds[y].values)
        for code, marker, colour in ((1, "o", "#ff7f0e"), (2, "x", "#d62728"), (3, "s", "k")):
            sel = cls == code
            if sel.any():
                name = "still settling when the run-on ended" if code == 1 else CLASSES[code]
                ax.scatter(X[sel], Y[sel], marker=marker, s=22, color=colour, label=f"{name} ({int(sel.sum())})")
        if (cls > 0).any():
            ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
        ax.set_title(_title(ds, "Settling time of the full model from rest"), fontsize=10)
    return path


def basin_map(ds, path: Path, dpi: int = 110) -> Path:
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    from gyroviz.core.params import Params
    from gyroviz.core.study import stable_states

    y, x = ds["basin"].dims[-2:]
    if x == "sigma" or y in INITIAL_FIRST:
        x, y = y, x
    base = Params.from_dict(json.loads(ds.attrs["base_params"]))
    xs = stable_states(base)
    k = max(len(xs), int(ds["basin"].max()) + 1, 1)
    colours = ["#bbbbbb", *["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b"][:k]]
    with _map_figure(path, dpi, (6.6, 7)) as (fig, ax):
        _mesh(ax, ds, "basin", x, y, cmap=ListedColormap(colours), norm=BoundaryNorm(np.arange(-1.5, k), k + 1))
        handles = [Patch(color=colours[0], label="no steady state (modulated)")]
        for i in range(k):
            a1 = 2 * np.hypot(*xs[i, :2]) if i < len(xs) else np.nan
            a2 = 2 * np.hypot(*xs[i, 2:]) if i < len(xs) else np.nan
            share = float((ds["basin"] == i).mean())
            handles.append(Patch(color=colours[i + 1],
                                 label=f"state {i}: a1 = {a1:.3g}, a2 = {a2:.3g} ({100 * share:.0f} %)"))
        fig.legend(handles=handles, loc="outside lower center", fontsize=8, ncols=1)
        ax.set_aspect("equal" if ds[x].attrs.get("scale") != "log" and ds[y].attrs.get("scale") != "log" else "auto")
        ax.set_title(_title(ds, f"Basins of attraction (slow flow) at σ = {base.sigma:g}, c1 = {base.c1:g}, "
                                f"c2 = {base.c2:g}"), fontsize=10)
    return path


def plot_study(path: str | Path) -> list[Path]:
    """The maps that apply to a study's results, as PNG beside the store (PATH-NAME.png)."""
    from gyroviz.study.store import open_results

    path = Path(path)
    ds = open_results(path).load()
    stem = path.with_suffix("") if path.suffix == ".zarr" else path
    out = []
    def two(v):
        return v in ds and ds[v].ndim == 2
    if two("n_stable"):
        out.append(uniqueness_map(ds, Path(f"{stem}-uniqueness.png")))
    if two("settle_tau"):
        out.append(settling_map(ds, Path(f"{stem}-settling.png")))
    if two("basin"):
        out.append(basin_map(ds, Path(f"{stem}-basins.png")))
    return out
