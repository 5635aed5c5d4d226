"""The frequency response a1(sigma), a2(sigma) drawn as a plot in a 2D view.

rerun 0.41 has no XY plot. A 2D view with drawn axes keeps the branches as data (hover shows
the values, the view zooms), is visible whatever timeline is active, and carries an operating
point that moves with the time cursor: the transient's envelope (sigma, a1(t)), (sigma, a2(t))
climbing onto the stable branch. A `sigma` timeline would blank every other view while
selected; an image could not be hovered, zoomed or animated.

Plot coordinates: x = W (sigma - s0) / (s1 - s0), y = H (1 - a / a_max), y down as in every
2D view; stable branches are solid lines, unstable ones dotted, folds are rings.
"""

from __future__ import annotations

import math

import numpy as np

W, H = 1.6, 1.0
LEGEND_X = 0.36  # legend labels centred here: above the low tails, clear of the peaks and of a narrow view's edge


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


def sigma_range(params, envelope_peak: float = 0.0) -> tuple[float, float]:
    """A detuning window that holds the resonance and the run's sigma.

    Half-width 6 max(c1, c2, omega_z, 3/8 alpha1 a^2) around the backbone-shifted resonance:
    the linewidth, the Coriolis splitting and the softening shift all fit in.
    """
    a = envelope_peak
    s = max(params.c1, params.c2, abs(params.omega_z), 0.375 * abs(params.alpha1) * a * a, 1e-9)
    centre = -0.375 * params.alpha1 * a * a / 2
    lo, hi = centre - 6 * s, centre + 6 * s
    return min(lo, params.sigma - s), max(hi, params.sigma + s)


def log_response(rr, rec, root: str, branches, *, sigma_run: float, colors: dict, env_t=None, env_a1=None,
                 env_a2=None, steady=None) -> None:
    """Log the response plot under `root` (static) and, if given, the moving operating point.

    `branches` has flat arrays sigma, a1, a2, stable, branch and optional folds (sigma, a1, a2).
    """
    sig = np.asarray(branches.sigma, float)
    a1 = np.asarray(branches.a1, float)
    a2 = np.asarray(branches.a2, float)
    stable = np.asarray(branches.stable, bool)
    ids = np.asarray(getattr(branches, "branch", np.zeros(len(sig), int)))
    s0, s1 = float(np.nanmin(sig)), float(np.nanmax(sig))
    s0, s1 = min(s0, sigma_run), max(s1, sigma_run)
    tops = [a1, a2, np.atleast_1d(env_a1 if env_a1 is not None else 0.0),
            np.atleast_1d(env_a2 if env_a2 is not None else 0.0)]
    for c in getattr(branches, "curves", None) or []:
        inside = (np.asarray(c.sigma) >= s0) & (np.asarray(c.sigma) <= s1)
        tops += [np.asarray(c.a1)[inside], np.asarray(c.a2)[inside]]
    amax = 1.08 * float(np.nanmax(np.concatenate(tops)))
    amax = amax if amax > 0 else 1.0
    X = lambda s: W * (np.asarray(s) - s0) / (s1 - s0)  # noqa: E731
    Y = lambda a: H * (1.0 - np.asarray(a) / amax)  # noqa: E731
    grey, faint = (150, 150, 150), (80, 80, 80)

    # axes, grid and tick labels --------------------------------------------------------------
    sexp = math.floor(math.log10(max(abs(s0), abs(s1))))
    aexp = math.floor(math.log10(amax))
    sscale, ascale = 10.0 ** sexp, 10.0 ** aexp
    sticks = nice_ticks(s0, s1, 6)
    aticks = nice_ticks(0.0, amax / 1.08, 5)
    grid = [[[X(v), 0.0], [X(v), H]] for v in sticks] + [[[0.0, Y(v)], [W, Y(v)]] for v in aticks]
    rr.log(f"{root}/grid", rr.LineStrips2D(grid, colors=faint, radii=-0.5, draw_order=0), static=True, recording=rec)
    rr.log(f"{root}/axes", rr.LineStrips2D([[[0, 0], [0, H], [W, H]]], colors=grey, radii=-1.0, draw_order=1),
           static=True, recording=rec)
    labels = [(X(v), H + 0.05, _tick_text(v, sscale)) for v in sticks] \
        + [(-0.07, Y(v), _tick_text(v, ascale)) for v in aticks] \
        + [(W / 2, H + 0.13, f"detuning σ  (×1e{sexp})"), (0.02, -0.07, f"a (rad ×1e{aexp})")]
    rr.log(f"{root}/ticks", rr.Points2D([[x, y] for x, y, _ in labels], labels=[s for *_, s in labels],
                                        radii=0.0, colors=grey, show_labels=True), static=True, recording=rec)

    # branches: the traced curves (ordered along their arclength) when given, else the flat
    # steady states grouped by branch id -------------------------------------------------------
    window = (s0 - 1e-12, s1 + 1e-12)
    for key in ("a1", "a2"):
        color = colors["gimbal" if key == "a1" else "plate"]
        strips, dots = [], []
        for cs, ca, cst in _pieces(branches, key, ids, sig, a1 if key == "a1" else a2, stable):
            inside = (cs >= window[0]) & (cs <= window[1])
            for r in _runs(inside & cst):
                if r.stop - r.start >= 2:
                    strips.append(np.column_stack([X(cs[r]), Y(ca[r])]))
            for r in _runs(inside & ~cst):
                dots.append(_dotted(np.column_stack([X(cs[r]), Y(ca[r])]), 0.012))
        name = "a₁ (drive φ)" if key == "a1" else "a₂ (sense θ)"
        rr.log(f"{root}/{key}/stable", rr.LineStrips2D(strips, colors=color, radii=-1.5, draw_order=3),
               static=True, recording=rec)
        if dots:
            rr.log(f"{root}/{key}/unstable", rr.Points2D(np.concatenate(dots), colors=color,
                                                         radii=-1.3, draw_order=3), static=True, recording=rec)
        rr.log(f"{root}/{key}/legend", rr.Points2D([[LEGEND_X, 0.05 if key == "a1" else 0.13]], labels=[name],
                                                   colors=color, radii=-4.0, show_labels=True),
               static=True, recording=rec)
    rr.log(f"{root}/legend", rr.Points2D([[LEGEND_X, 0.21], [LEGEND_X, 0.29]],
                                         labels=["solid stable · dotted unstable", "○ fold · red Hopf · white: now"],
                                         colors=grey, radii=0.0, show_labels=True), static=True, recording=rec)
    bb = getattr(branches, "backbone", None)
    if bb is not None and len(getattr(bb, "sigma", ())):
        pts = []
        for m in np.unique(bb.mode):
            sel = bb.mode == m
            pts += [_dotted(np.column_stack([X(bb.sigma[sel]), Y(bb.a1[sel])]), 0.02),
                    _dotted(np.column_stack([X(bb.sigma[sel]), Y(bb.a2[sel])]), 0.02)]
        pts = np.concatenate(pts)
        pts = pts[(pts[:, 0] >= 0) & (pts[:, 0] <= W) & (pts[:, 1] >= 0) & (pts[:, 1] <= H)]
        if len(pts):
            rr.log(f"{root}/backbone", rr.Points2D(pts, colors=(120, 120, 120), radii=-0.8, draw_order=2),
                   static=True, recording=rec)
    for what, color in (("folds", (235, 235, 235)), ("hopf", (230, 80, 80))):
        f = np.asarray(getattr(branches, what, np.empty((0, 3))), float).reshape(-1, 3)
        if len(f):
            pts = np.concatenate([np.column_stack([X(f[:, 0]), Y(f[:, 1])]), np.column_stack([X(f[:, 0]), Y(f[:, 2])])])
            rr.log(f"{root}/{what}", rr.Points2D(pts, colors=color, radii=-3.0, draw_order=4),
                   static=True, recording=rec)

    # the run: its detuning, steady point and moving operating point ----------------------------
    xs = float(X(sigma_run))
    rr.log(f"{root}/sigma", rr.LineStrips2D([[[xs, 0.0], [xs, H]]], colors=(200, 200, 200, 90), radii=-0.7,
                                            draw_order=2), static=True, recording=rec)
    if steady is not None:
        rr.log(f"{root}/steady", rr.Points2D([[xs, Y(steady[0])], [xs, Y(steady[1])]],
                                             colors=[colors["gimbal"], colors["plate"]], radii=-3.5, draw_order=5),
               static=True, recording=rec)
    if env_t is not None and env_a1 is not None and len(env_a1):
        n = len(env_a1)
        pos = np.empty((n, 2, 2))
        pos[:, :, 0] = xs
        pos[:, 0, 1] = Y(env_a1)
        pos[:, 1, 1] = Y(env_a2)
        rr.log(f"{root}/operating", rr.Points2D.from_fields(colors=[(255, 255, 255), (255, 255, 255)],
                                                            radii=-5.0, draw_order=6),
               static=True, recording=rec)
        rr.send_columns(f"{root}/operating", indexes=env_t,
                        columns=rr.Points2D.columns(positions=pos.reshape(-1, 2)).partition([2] * n),
                        recording=rec)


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


def bounds():
    """Visual bounds of the plot (for the blueprint)."""
    return [-0.2, W + 0.06], [-0.14, H + 0.2]
