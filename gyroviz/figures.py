"""The paper's Figs. 3-5, recomputed with the corrected equations (PNG and SVG).

matplotlib is an optional extra (``pip install 'gyroviz[figures]'``); it is imported only here,
on first use, never by gyroviz.core.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gyroviz.core.periods import by_period
from gyroviz.errors import GyrovizError, ParameterError
from gyroviz.files import replacing

FORMATS = ("png", "svg")
GREY, BLACK = "0.55", "black"
CUT_MS = 6.0  # marker size of a Fig. 5 sweep step still settling (settled steps: 4)
CUT_LABEL = "still settling when the run-on ended"


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise GyrovizError("matplotlib is not installed; install the figures extra: "
                           "pip install 'gyroviz[figures]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "savefig.dpi": 150,
                         "axes.formatter.use_mathtext": True, "svg.fonttype": "none"})
    return plt


def _save(fig, out: Path, name: str, formats) -> list[Path]:
    paths = []
    for ext in formats:
        target = out / f"{name}.{ext}"
        with replacing(target) as part:
            fig.savefig(part, format=ext, bbox_inches="tight")
        paths.append(target)
    return paths


def _per_period_max(tau, y, n):
    return by_period(tau, n).mean(axis=1), np.abs(by_period(y, n)).max(axis=1)


def figure3(plt, tau_end: float = 4.0e5):
    """Time histories of phi and theta from (30)-(31), with the slow-flow envelope."""
    from gyroviz.core.analytic import analytic_solution
    from gyroviz.core.slowflow import slow_flow
    from gyroviz.presets import preset

    params = preset("paper")
    # the oscillation, drawn as its per-period extremes from 32 samples per period (a plain
    # line plot of 10^5 periods samples the crests unevenly and seems to miss the envelope)
    n = 32
    tau = np.arange(0.0, tau_end, params.drive_period / n)
    phi, theta = np.empty_like(tau), np.empty_like(tau)
    for i in range(0, len(tau), 200_000):
        block = np.concatenate([[0.0], tau[i:i + 200_000]]) if i else tau[:200_000]
        sol = analytic_solution(slow_flow(params, tau=block))
        k = len(block) - (1 if i else 0)
        phi[i:i + k], theta[i:i + k] = sol.phi[-k:], sol.theta[-k:]
    env = slow_flow(params, tau_end)
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 4.6), sharex=True)
    t_mid = by_period(tau, n).mean(axis=1)
    for ax, y, a, label in ((axes[0], phi, env.a1, r"$\varphi$"), (axes[1], theta, env.a2, r"$\vartheta$")):
        blocks = by_period(y, n)
        ax.fill_between(t_mid, blocks.min(axis=1), blocks.max(axis=1), color=GREY, lw=0, rasterized=True,
                        label="(30)-(31)")
        ax.plot(env.tau, a, color=BLACK, lw=1.8)
        ax.plot(env.tau, -a, color=BLACK, lw=1.8)
        ax.set_ylabel(label + " [rad]")
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
        # a few drive periods, so the fast oscillation under the envelope is visible
        ins = ax.inset_axes([0.70, 0.30, 0.26, 0.36])  # between the envelope lines
        t0 = 0.75 * tau_end
        fine = np.linspace(t0, t0 + 5 * params.drive_period, 400)
        y_fine = analytic_solution(slow_flow(params, tau=np.concatenate([[0.0], fine])))
        ins.plot(fine, (y_fine.phi if label == r"$\varphi$" else y_fine.theta)[1:], color=BLACK, lw=0.8)
        ins.set_xticks([]), ins.set_yticks([])
        ins.set_title(f"5 periods at τ = {t0:.0f}", fontsize=7)
    axes[1].set_xlabel(r"$\tau$")
    axes[0].set_title(f"Fig. 3 — time histories, paper case (c = {params.c1:g}, $\\omega_z$ = {params.omega_z:g}); "
                      "thick: envelope $\\pm a_k$", fontsize=9)
    axes[1].set_xlim(0, tau_end)
    return fig


def figure4(plt, tau_end: float = 4.0e5, rtol: float = 1e-10):
    """Residuals of (30)-(31) in eqs. (9)-(10), corrected vs printed (26), and the error against
    an integration (docs/errata.md, E20)."""
    from gyroviz.core.analytic import analytic_solution, solution_error
    from gyroviz.core.simulate import simulate
    from gyroviz.core.slowflow import slow_flow
    from gyroviz.presets import preset

    params = preset("paper")
    n = 16
    tau = np.arange(0.0, tau_end, params.drive_period / n)
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.4), sharex=True)
    for eq, color, label in (("paper", GREY, "printed (26)-(27)"), ("corrected", BLACK, "corrected")):
        r = analytic_solution(slow_flow(params, tau=tau, equations=eq)).residuals()
        for ax, d in ((axes[0], r.Delta1), (axes[1], r.Delta2)):
            t, m = _per_period_max(tau, d, n)
            ax.semilogy(t, m, color=color, lw=0.9, label=label)
    axes[0].set_ylabel(r"$|\Delta_1|$ (max per period)")
    axes[1].set_ylabel(r"$|\Delta_2|$ (max per period)")
    axes[0].legend(loc="center right", fontsize=8)
    for ax in axes:
        ax.yaxis.set_major_locator(plt.matplotlib.ticker.LogLocator(subs=(1.0, 3.0), numticks=8))
        ax.yaxis.set_major_formatter(plt.matplotlib.ticker.LogFormatterSciNotation(labelOnlyBase=False))
        ax.yaxis.set_minor_formatter(plt.matplotlib.ticker.NullFormatter())
    axes[0].set_title("Fig. 4 — residuals of the analytic solution in eqs. (9)-(10), paper case", fontsize=9)
    run = simulate(params, tau_end, samples_per_period=n, rtol=rtol, atol=1e-15)
    err = solution_error(run)
    for y, color, label in ((err.phi, BLACK, r"$\varphi$"), (err.theta, GREY, r"$\vartheta$")):
        t, m = _per_period_max(run.tau, y, n)
        axes[2].semilogy(t, m, color=color, lw=0.9, label=label)
    axes[2].set_ylabel("|analytic − numerical|")
    axes[2].legend(loc="upper right", fontsize=8, ncols=2,
                   title=f"max rel. error {max(err.rel_phi, err.rel_theta):.1e}", title_fontsize=7)
    axes[2].set_xlabel(r"$\tau$")
    axes[2].set_xlim(0, tau_end)
    axes[2].set_title(f"error against the cubic model integrated by DOP853, rtol = {rtol:g}: "
                      "a small residual is not yet a small error", fontsize=9)
    return fig


def figure5(plt, sweep_model: str = "cubic", sweep_points: int = 25,
            sigma=(-2.5e-4, 1.5e-4), progress: Callable[[str], None] | None = None, calls=None):
    """Amplitudes vs detuning for c = 2.2e-5 (grey) and 4.0e-5 (black), with sweeps.

    Up- and down-sweeps start from rest at the ends of the range. A stable branch that neither
    reaches (one bounded by Hopf points or folds on both sides, which a sweep from rest meets or
    misses depending on the grid step) is swept as well, both ways from a state on it (squares),
    so the hysteresis loops the figure shows do not depend on the grid. The sweeps are
    independent tasks on `calls` (a `gyroviz.core.parallel.Calls`: the Dask cluster of the
    studies; default a local one).
    """
    from gyroviz.core.parallel import Calls
    from gyroviz.core.sweep import sweep
    from gyroviz.presets import preset

    grid = np.linspace(sigma[0], sigma[1], 1201)
    sw_sigma = np.linspace(-2.0e-4, 0.8e-4, sweep_points)
    cases = [(n, d) for n in ("paper-small-damping", "paper-large-damping") for d in ("up", "down")]
    own = calls is None
    calls = Calls(workers=0 if sweep_model == "slowflow" else None) if own else calls
    if progress:
        progress(f"{len(cases)} sweeps with the {sweep_model} model")
    # the four sweeps are independent: on every core at once
    try:
        sweeps = dict(zip(cases, calls.run([functools.partial(sweep, preset(n), sw_sigma, d, sweep_model,
                                                              progress=False) for n, d in cases])))
        fig = _figure5(plt, sweeps, sweep_model, sw_sigma, grid, sigma, progress, calls)
    finally:
        if own:
            calls.close()
    return fig


def _figure5(plt, sweeps, sweep_model, sw_sigma, grid, sigma, progress, calls):
    from matplotlib.legend_handler import HandlerTuple

    from gyroviz.core.response import frequency_response
    from gyroviz.core.study import MODULATED, SETTLING
    from gyroviz.core.sweep import on_state, sweep, unvisited
    from gyroviz.presets import preset

    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.9), sharex=True)
    cut_markers: list[str] = []  # of the sweeps with a step still settling, in the legend's order
    for name, color in (("paper-small-damping", GREY), ("paper-large-damping", BLACK)):
        params = preset(name)
        b = frequency_response(params, grid)
        for c in b.curves:
            for i0, i1 in c.segments():
                for ax, a in ((axes[0], c.a1), (axes[1], c.a2)):
                    ax.plot(c.sigma[i0:i1], a[i0:i1], color=color, lw=1.4, ls="-" if c.stable[i0] else "--")
        for ax, k in ((axes[0], 1), (axes[1], 2)):
            if len(b.folds):
                ax.plot(b.folds[:, 0], b.folds[:, k], "o", mfc="white", mec=color, ms=5, zorder=5)
            if len(b.hopf):
                ax.plot(b.hopf[:, 0], b.hopf[:, k], "D", mfc=color, mec=color, ms=3.5, zorder=5)
        runs = []
        for direction, marker in (("up", "^"), ("down", "v")):
            runs.append((sweeps[name, direction], marker))
        starts = []
        for sig0, a1, P1, a2, P2 in unvisited(b, [sw for sw, _ in runs]):
            start = on_state(params, sig0, a1, P1, a2, P2)
            for direction, side in (("down", sw_sigma < sig0), ("up", sw_sigma > sig0)):
                if progress:
                    progress(f"{name}: {direction}-sweep from the branch at sigma = {sig0:.3g}")
                starts.append(lambda start=start, sig0=sig0, side=side, direction=direction: sweep(
                    start, np.concatenate([[sig0], sw_sigma[side]]), direction, sweep_model, progress=False))
        runs += [(sw, "s") for sw in calls.run(starts)]
        for sw, marker in runs:
            for ax, a, rng in ((axes[0], sw.a1, sw.a1_range), (axes[1], sw.a2, sw.a2_range)):
                # a step that never settles because the motion is modulated shows its range
                mod = sw.classes == MODULATED
                ax.plot(sw.sigma[~mod], a[~mod], marker, color=color, ms=4, mfc="none", mew=0.9)
                # one still moving when its run-on ended: its value is not yet a steady state, so
                # its sweep's marker filled and larger, to stand out where up, down and branch
                # markers overlap on one settled point
                cut = sw.classes == SETTLING
                if cut.any():
                    ax.plot(sw.sigma[cut], a[cut], marker, color=color, ms=CUT_MS, mew=0.9, zorder=4)
                    if marker not in cut_markers:
                        cut_markers.append(marker)
                if mod.any():
                    ax.vlines(sw.sigma[mod], rng[mod, 0], rng[mod, 1], color=color, lw=0.9, alpha=0.7)
    h = [plt.Line2D([], [], color=GREY, lw=1.4, label="c = 2.2e-5"),
         plt.Line2D([], [], color=BLACK, lw=1.4, label="c = 4.0e-5"),
         plt.Line2D([], [], color="0.3", ls="--", lw=1.2, label="unstable"),
         plt.Line2D([], [], ls="", marker="o", mfc="white", mec="0.3", label="fold (jump)"),
         plt.Line2D([], [], ls="", marker="D", color="0.3", ms=3.5, label="Hopf"),
         plt.Line2D([], [], ls="", marker="^", mfc="none", color="0.3", label=f"up-sweep ({sweep_model})"),
         plt.Line2D([], [], ls="", marker="v", mfc="none", color="0.3", label=f"down-sweep ({sweep_model})"),
         plt.Line2D([], [], ls="", marker="s", mfc="none", color="0.3", ms=4, label="sweep started on a branch"),
         plt.Line2D([], [], color="0.3", lw=0.9, label="modulated: amplitude range")]
    labels = [x.get_label() for x in h]
    if cut_markers:
        # one entry for the style (filled, larger), showing the marker of each kind of sweep that has such steps
        h.append(tuple(plt.Line2D([], [], ls="", marker=m, color="0.3", ms=CUT_MS, mew=0.9)
                       for m in sorted(cut_markers, key="^vs".index)))
        labels.append(CUT_LABEL)
    axes[0].set_ylabel(r"$a_1$ (drive, $\varphi$) [rad]")
    axes[1].set_ylabel(r"$a_2$ (sense, $\vartheta$) [rad]")
    for ax in axes:
        ax.set_xlabel(r"detuning $\sigma$")
        ax.set_xlim(*sigma)
        ax.set_ylim(bottom=0)
        ax.ticklabel_format(style="sci", scilimits=(-2, 2))
    fig.legend(h, labels, fontsize=7.5, loc="lower center", ncols=5, frameon=False, handlelength=3.2,
               handler_map={tuple: HandlerTuple(ndivide=None, pad=0.2)})
    fig.suptitle("Fig. 5 — steady-state amplitude vs detuning (slow flow, corrected); "
                 "solid stable, dashed unstable", fontsize=9)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    return fig


def make_figures(out: str | Path = "figures", *, formats=FORMATS, which=(3, 4, 5), sweep_model: str = "cubic",
                 sweep_points: int = 25, progress: Callable[[str], None] | None = None,
                 scheduler: str | None = None, workers: int | None = None) -> list[Path]:
    """Write fig3, fig4, fig5 (PNG and SVG) into `out`; returns the paths written.

    The sweeps of Fig. 5 run as Dask tasks: on a local cluster of `workers` threads (default: the
    cores; 0: one after the other, here), or on the cluster at `scheduler`.
    """
    from gyroviz.core.parallel import Calls

    plt = _pyplot()
    out = Path(out)
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise ParameterError(f"format {bad[0]!r} is not allowed; allowed: {', '.join(FORMATS)}")
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {str(out)!r} is not allowed: it exists and is not a directory")
    bad = [k for k in which if k not in (3, 4, 5)]
    if bad:
        raise ParameterError(f"figure {bad[0]!r} is not allowed; allowed: 3, 4, 5")
    if workers is None and scheduler is None and sweep_model == "slowflow":
        workers = 0  # milliseconds a step: no cluster to start
    calls = Calls(scheduler, workers)  # checks workers; connects when the sweeps start
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    with calls:
        makers = {3: lambda: figure3(plt), 4: lambda: figure4(plt),
                  5: lambda: figure5(plt, sweep_model, sweep_points, progress=progress, calls=calls)}
        for k in which:
            if progress:
                progress(f"figure {k}")
            fig = makers[k]()
            paths += _save(fig, out, f"fig{k}", formats)
            plt.close(fig)
    return paths
