"""The frequency response a1(sigma), a2(sigma) drawn as a plot in a 2D view.

rerun 0.41 has no XY plot. A 2D view with drawn axes keeps the branches as data (hover shows
the values, the view zooms), is visible whatever timeline is active, and carries an operating
point that moves with the time cursor: the transient's envelope (sigma, a1(t)), (sigma, a2(t))
climbing onto the stable branch. A `sigma` timeline would blank every other view while
selected; an image could not be hovered, zoomed or animated.

Plot coordinates: x = W (sigma - s0) / (s1 - s0), y = H (1 - a / a_max), y down as in every
2D view. Stable branches are solid lines, unstable ones dotted; folds are yellow diamonds,
Hopf points red squares, the operating point a white dot. The legend sits under the x axis,
outside the curves, as coloured labels (a 2D view has no legend of its own).
"""

from __future__ import annotations

import math

import numpy as np

W, H = 1.6, 1.0
GREY, FAINT = (150, 150, 150), (70, 70, 70)
FOLD_COLOR = (250, 205, 40)
HOPF_COLOR = (235, 60, 90)
NOW_COLOR = (255, 255, 255)
SIGMA_COLOR = (200, 200, 200, 110)
MARK = 0.028  # half-size of the fold and Hopf markers (plot units)
LEGEND_ROWS = (H + 0.24, H + 0.33, H + 0.42)  # y of the legend rows, under the x-axis title


def nice_ticks(lo: float, hi: float, n: int = 5) -> np.ndarray:
    """Round tick values covering [lo, hi] (about n of them)."""
    if not hi > lo:
        return np.array([lo])
    raw = (hi - lo) / n
    mag = 10 ** math.floor(math.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10 * mag)
    return np.arange(math.ceil(lo / step - 1e-9) * step, hi + 1e-9 * step, step)


def _tick_text(v: float, scale: float) -> str:
    x = v / scale
    return "0" if abs(x) < 1e-9 else f"{x:g}"


def _runs(mask: np.ndarray) -> list[slice]:
    """Slices of consecutive True values."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2])]


def angle_unit(a_max: float) -> tuple[str, float]:
    """(name, factor) of the angle unit in which `a_max` reads as 1 ... 1000."""
    for name, factor in (("rad", 1.0), ("mrad", 1e3), ("µrad", 1e6), ("nrad", 1e9)):
        if a_max * factor >= 1.0:
            return name, factor
    return "nrad", 1e9


def log_response(rr, rec, root: str, branches, *, sigma_run: float, colors: dict, env_t=None, env_a1=None,
                 env_a2=None) -> None:
    """Log the response plot under `root` (static) and, if given, the moving operating point.

    `branches` has flat arrays sigma, a1, a2, stable, branch, optional folds and hopf
    (k x 3: sigma, a1, a2) and optional traced `curves`.
    """
    sig = np.asarray(branches.sigma, float)
    s0, s1 = min(float(np.nanmin(sig)), sigma_run), max(float(np.nanmax(sig)), sigma_run)
    amax = _amax(branches, s0, s1, env_a1, env_a2)
    X = lambda s: W * (np.asarray(s) - s0) / (s1 - s0)  # noqa: E731
    Y = lambda a: H * (1.0 - np.asarray(a) / amax)  # noqa: E731
    _log_axes(rr, rec, root, s0, s1, amax, X, Y)
    unstable = _log_branches(rr, rec, root, branches, (s0, s1), colors, X, Y)
    _log_special_points(rr, rec, root, branches, X, Y)
    _log_legend(rr, rec, root, colors, {what for what in ("folds", "hopf") if len(_special(branches, what))}
                | ({"unstable"} if unstable else set()))
    xs = float(X(sigma_run))
    rr.log(f"{root}/sigma", rr.LineStrips2D([[[xs, 0.0], [xs, H]]], colors=SIGMA_COLOR, radii=-0.7, draw_order=2),
           static=True, recording=rec)
    if env_t is not None and env_a1 is not None and len(env_a1):
        _log_operating_point(rr, rec, root, env_t, xs, Y(env_a1), Y(env_a2))


def _amax(branches, s0: float, s1: float, env_a1, env_a2) -> float:
    tops = [np.asarray(branches.a1, float), np.asarray(branches.a2, float),
            np.atleast_1d(env_a1 if env_a1 is not None else 0.0), np.atleast_1d(env_a2 if env_a2 is not None else 0.0)]
    for c in getattr(branches, "curves", None) or []:
        inside = (np.asarray(c.sigma) >= s0) & (np.asarray(c.sigma) <= s1)
        tops += [np.asarray(c.a1)[inside], np.asarray(c.a2)[inside]]
    amax = 1.08 * float(np.nanmax(np.concatenate(tops)))
    return amax if amax > 0 else 1.0


def _log_axes(rr, rec, root, s0, s1, amax, X, Y) -> None:
    """Grid, axes, tick labels and axis titles: sigma as a x 10^k, a in mrad (or the unit that reads)."""
    sexp = math.floor(math.log10(max(abs(s0), abs(s1))))
    unit, factor = angle_unit(amax / 1.08)
    sticks = nice_ticks(s0, s1, 6)
    aticks = nice_ticks(0.0, amax / 1.08, 5)
    grid = [[[X(v), 0.0], [X(v), H]] for v in sticks] + [[[0.0, Y(v)], [W, Y(v)]] for v in aticks]
    rr.log(f"{root}/grid", rr.LineStrips2D(grid, colors=FAINT, radii=-0.5, draw_order=0), static=True, recording=rec)
    rr.log(f"{root}/axes", rr.LineStrips2D([[[0, 0], [0, H], [W, H]]], colors=GREY, radii=-1.0, draw_order=1),
           static=True, recording=rec)
    labels = [(X(v), H + 0.05, _tick_text(v, 10.0 ** sexp)) for v in sticks] \
        + [(-0.08, Y(v), _tick_text(v, 1.0 / factor)) for v in aticks] \
        + [(W / 2, H + 0.14, f"detuning σ (×1e{sexp})"), (0.06, -0.07, f"a ({unit})")]
    rr.log(f"{root}/ticks", rr.Points2D([[x, y] for x, y, _ in labels], labels=[s for *_, s in labels],
                                        radii=0.0, colors=GREY, show_labels=True), static=True, recording=rec)


def _log_branches(rr, rec, root, branches, window, colors, X, Y) -> bool:
    """The traced curves (ordered along their arclength) when given, else the flat steady
    states grouped by branch id: solid where stable, dotted where unstable (True if any)."""
    any_unstable = False
    sig = np.asarray(branches.sigma, float)
    stable = np.asarray(branches.stable, bool)
    ids = np.asarray(getattr(branches, "branch", np.zeros(len(sig), int)))
    lo, hi = window[0] - 1e-12, window[1] + 1e-12
    for key in ("a1", "a2"):
        color = colors["gimbal" if key == "a1" else "plate"]
        strips, dots = [], []
        for cs, ca, cst in _pieces(branches, key, ids, sig, np.asarray(getattr(branches, key), float), stable):
            inside = (cs >= lo) & (cs <= hi)
            for r in _runs(inside & cst):
                if r.stop - r.start >= 2:
                    strips.append(np.column_stack([X(cs[r]), Y(ca[r])]))
            for r in _runs(inside & ~cst):
                dots.append(_dotted(np.column_stack([X(cs[r]), Y(ca[r])]), 0.012))
        rr.log(f"{root}/{key}/stable", rr.LineStrips2D(strips, colors=color, radii=-1.5, draw_order=3),
               static=True, recording=rec)
        if dots:
            any_unstable = True
            rr.log(f"{root}/{key}/unstable", rr.Points2D(np.concatenate(dots), colors=color, radii=-1.3, draw_order=3),
                   static=True, recording=rec)
    return any_unstable


def _marker(x: float, y: float, shape: str) -> list[list[float]]:
    """A closed polyline: a diamond or a square around (x, y)."""
    m = MARK
    if shape == "diamond":
        return [[x, y - m], [x + m, y], [x, y + m], [x - m, y], [x, y - m]]
    return [[x - m, y - m], [x + m, y - m], [x + m, y + m], [x - m, y + m], [x - m, y - m]]


def _special(branches, what: str) -> np.ndarray:
    """The folds or Hopf points of `branches` as (k, 3): sigma, a1, a2."""
    return np.asarray(getattr(branches, what, np.empty((0, 3))), float).reshape(-1, 3)


def _log_special_points(rr, rec, root, branches, X, Y) -> None:
    """Folds (where the response jumps) as yellow diamonds, Hopf points as red squares."""
    for what, color, shape in (("folds", FOLD_COLOR, "diamond"), ("hopf", HOPF_COLOR, "square")):
        f = _special(branches, what)
        if len(f):
            xs = np.concatenate([X(f[:, 0]), X(f[:, 0])])
            ys = np.concatenate([Y(f[:, 1]), Y(f[:, 2])])
            rr.log(f"{root}/{what}", rr.LineStrips2D([_marker(x, y, shape) for x, y in zip(xs, ys)], colors=color,
                                                     radii=-1.6, draw_order=4), static=True, recording=rec)


def _log_legend(rr, rec, root, colors, special: set) -> None:
    """One coloured label per drawn thing, in three rows under the x axis (a label is centred
    on its point, so the rows hold few, short entries that cannot run into each other); the
    unstable branches, folds and Hopf points only when there are some."""
    one, two, three = LEGEND_ROWS
    marks = [*([("◇ fold (jump)", FOLD_COLOR)] if "folds" in special else []),
             *([("□ Hopf", HOPF_COLOR)] if "hopf" in special else []),
             ("● now", NOW_COLOR), ("| run's σ", SIGMA_COLOR[:3])]
    entries = [(0.25 * W, one, "a₁ drive φ", colors["gimbal"]), (0.75 * W, one, "a₂ sense θ", colors["plate"]),
               (0.5 * W, two, "solid: stable · dotted: unstable" if "unstable" in special else "solid: stable", GREY)]
    entries += [((i + 0.5) / len(marks) * W, three, label, color) for i, (label, color) in enumerate(marks)]
    rr.log(f"{root}/legend", rr.Points2D([[x, y] for x, y, *_ in entries], labels=[e[2] for e in entries],
                                         colors=[e[3] for e in entries], radii=0.0, show_labels=True),
           static=True, recording=rec)


def _log_operating_point(rr, rec, root, env_t, xs: float, y1: np.ndarray, y2: np.ndarray) -> None:
    """(sigma, a1(t)) and (sigma, a2(t)): two white dots that follow the time cursor."""
    n = len(y1)
    pos = np.empty((n, 2, 2))
    pos[:, :, 0] = xs
    pos[:, 0, 1] = y1
    pos[:, 1, 1] = y2
    rr.log(f"{root}/operating", rr.Points2D.from_fields(colors=[NOW_COLOR, NOW_COLOR], radii=-5.0, draw_order=6),
           static=True, recording=rec)
    rr.send_columns(f"{root}/operating", indexes=env_t,
                    columns=rr.Points2D.columns(positions=pos.reshape(-1, 2)).partition([2] * n), recording=rec)


def _pieces(branches, key: str, ids, sig, a, stable):
    """(sigma, a, stable) along each curve: `branches.curves` if present, else per branch id."""
    curves = getattr(branches, "curves", None)
    if curves:
        for c in curves:
            yield np.asarray(c.sigma, float), np.asarray(getattr(c, key), float), np.asarray(c.stable, bool)
        return
    for b in np.unique(ids):
        sel = np.flatnonzero(ids == b)
        yield sig[sel], a[sel], stable[sel]


def _dotted(line: np.ndarray, spacing: float) -> np.ndarray:
    """Points every `spacing` along a polyline (plot units): an evenly dotted line."""
    if len(line) < 2:
        return line
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])
    at = np.arange(0.0, arc[-1] + 1e-12, spacing)
    return np.column_stack([np.interp(at, arc, line[:, 0]), np.interp(at, arc, line[:, 1])])


def bounds() -> tuple[list[float], list[float]]:
    """Visual bounds of the plot with its tick labels, axis titles and legend (for the blueprint)."""
    return [-0.2, W + 0.08], [-0.14, LEGEND_ROWS[-1] + 0.06]
