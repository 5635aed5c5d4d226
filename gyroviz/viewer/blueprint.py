"""The default layout, built in code, in three columns: the 3D device large; the angles with
their envelopes and, under them, the energies (with the residuals, the error of the analytic
solution, the energy parts and the rates in tabs), stacked so their time axes line up; the
frequency response and the summary.

Every time-series panel has a fixed y range in the unit its values were logged in
(`gyroviz.viewer.plots.Scales`): phi and theta share one, and the tick labels of the stacked
panels are equally wide, so the panels share one left margin. Legends are off: each title
says what its colours are, so no legend box covers the data (the hover label still names
every series).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

from gyroviz.viewer import entities as E
from gyroviz.viewer import response
from gyroviz.viewer.plots import Scales

PanelState = Literal["collapsed", "expanded", "hidden"]


def panel_titles(scales: Scales | None) -> dict[str, str]:
    """Title of each time-series panel (entity folder -> title), with its unit: at most ~48
    characters, what the first tab of a tab group shows at 1280x720. Without `scales` the
    titles name no unit (the runs logged may not share one)."""
    def u(scale) -> str:
        return "" if scales is None else f" ({scale.unit})"

    s = scales
    return {
        E.PHI: f"φ drive angle{u(s and s.angle)} · white ±a₁ slow-flow envelope",
        E.THETA: f"θ sense angle{u(s and s.angle)} · white ±a₂ slow-flow envelope",
        E.ENERGY: f"energy{u(s and s.energy)} · drive blue ↔ sense orange",
        E.RESIDUAL: "log₁₀ residual of (30)-(31) · Δ₁ blue, Δ₂ orange",
        E.ERROR: f"analytic − run{u(s and s.error)} · φ blue, θ orange",
        E.ENERGY_PARTS: f"T, V{u(s and s.energy)} · dark kinetic, light potential",
        E.RATES: f"rates dφ/dτ blue, dθ/dτ orange{u(s and s.rates)}",
    }


def device_eye(size: float, distance: float = 1.0):
    """The 3D camera on the device of size `size` (scene units): from the front right, above,
    far enough that the labels beside the device stay in view; `distance` > 1 steps back
    (a narrow view)."""
    import rerun.blueprint as rrb

    d = distance * size
    return rrb.EyeControls3D(position=[1.05 * d, -1.3 * d, 0.95 * d], look_target=[0.0, 0.0, -0.06 * size],
                             eye_up=[0.0, 0.0, 1.0])


def build_blueprint(*, prefixes: Sequence[str] = ("/",), exaggerate: float | None = None,
                    exaggerate_turn: float | None = None, response_plot: bool = True,
                    residuals: bool = True, analytic: bool = False, scales: Scales | None = None,
                    drive_period_s: float | None = None, size: float = 1.4, time_panel: PanelState = "collapsed",
                    legend: str | None = None, tab: str | None = None):
    """The default `rerun.blueprint.Blueprint` of one run (or of several, for `compare`).

    Parameters
    ----------
    prefixes : sequence of str
        Entity-path prefix of each run; each gets its own 3D view, the plots overlay them.
    exaggerate, exaggerate_turn : float, optional
        Shown in the 3D view's title.
    response_plot, residuals, analytic : bool
        Include the frequency-response, residual and analytic-error views.
    scales : gyroviz.viewer.plots.Scales, optional
        Units and y ranges of the panels (`LogInfo.scales`); without them the panels scale
        themselves and the titles say the units of the run's arrays.
    drive_period_s : float, optional
        Not used any more (the time panel plays the strobe timeline at
        `gyroviz.viewer.motion.PLAYBACK_SPEED`); kept so that callers need not change.
    size : float
        Size of the device in scene units (mm, `LogInfo.size`), to place the camera.
    time_panel : {"collapsed", "expanded", "hidden"}
        State of the time panel.
    legend : {"LeftTop", "RightTop", "LeftBottom", "RightBottom"}, optional
        Show the plot legends in that corner (e.g. to tell the runs of a compare apart);
        default off, the titles name the colours.
    tab : str, optional
        The entity folder of the lower panel shown first (`entities.ENERGY`, `RESIDUAL`,
        `ERROR`, `ENERGY_PARTS`, `RATES`); default the analytic error when it is drawn (it was
        asked for), else the energies.
    """
    import rerun.blueprint as rrb

    def under(path: str) -> list[str]:
        return [f"{E.join(p, path)}/**" for p in prefixes]

    title = "device 3D"
    if exaggerate is not None:
        title += f" · φ, θ ×{exaggerate:g}"
    if exaggerate_turn is not None:
        title += f" · Ω_z·t ×{exaggerate_turn:g}"
    eye = device_eye(size)
    views3d = [rrb.Spatial3DView(origin=E.join(p, E.WORLD), name=title if len(prefixes) == 1 else f"{title} {p}",
                                 background=(22, 24, 30), eye_controls=eye,
                                 line_grid=rrb.LineGrid3D(visible=False))
               for p in prefixes]
    three_d = views3d[0] if len(views3d) == 1 else rrb.Vertical(*views3d)

    titles = panel_titles(scales)
    ranges = {} if scales is None else {
        E.PHI: scales.angle.range, E.THETA: scales.angle.range, E.ENERGY: scales.energy.range,
        E.ENERGY_PARTS: scales.energy.range, E.RATES: scales.rates.range, E.RESIDUAL: scales.residual,
        E.ERROR: scales.error.range}

    def plot(path: str):
        r = ranges.get(path)
        return rrb.TimeSeriesView(
            name=titles[path], origin="/", contents=under(path),
            axis_y=rrb.ScalarAxis(range=r, zoom_lock=False) if r is not None else None,
            plot_legend=rrb.PlotLegend(corner=legend or "LeftTop", visible=legend is not None))  # type: ignore[arg-type]

    lower = [E.ENERGY, *([E.RESIDUAL] if residuals else []), *([E.ERROR] if analytic else []), E.ENERGY_PARTS,
             E.RATES]
    first = tab or (E.ERROR if analytic else E.ENERGY)
    # the shown tab goes first: the tab bar is narrower than the titles, and only the first is in view
    lower = [first] + [p for p in lower if p != first] if first in lower else lower
    tabs = rrb.Tabs(*(plot(path) for path in lower), active_tab=0)
    side: list[Any] = []
    if response_plot:
        x_range, y_range = response.bounds()
        side.append(rrb.Spatial2DView(name="frequency response a(σ)", origin="/",
                                      contents=under(E.RESPONSE),
                                      visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range),
                                      background=(22, 24, 30)))
    # one document per view: Rerun 0.41 shows only one text document in a TextDocumentView
    texts = [rrb.TextDocumentView(name="summary & parameters" if len(prefixes) == 1 else f"summary {p.rsplit('/', 1)[-1]}",
                                  origin=E.join(p, E.SUMMARY)) for p in prefixes]
    side.append(texts[0] if len(texts) == 1 else rrb.Tabs(*texts))
    # three rows of equal height: phi and theta on one scale, then the energies and the rest in
    # tabs; equal heights and equally wide tick labels give one left margin
    plots = rrb.Vertical(plot(E.PHI), plot(E.THETA), tabs, row_shares=[1, 1, 1])
    right = rrb.Vertical(*side, row_shares=[1, 1][: len(side)])
    from gyroviz.viewer.motion import PLAYBACK_SPEED, TIMELINE_STROBE
    return rrb.Blueprint(
        rrb.Horizontal(three_d, plots, right, column_shares=[5, 4, 3]),
        rrb.TimePanel(timeline=TIMELINE_STROBE, playback_speed=PLAYBACK_SPEED, play_state="paused", state=time_panel),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        collapse_panels=False,
    )


def blueprint_for(info, params, *, response_plot: bool, prefixes: Sequence[str] = ("/",),
                  time_panel: PanelState = "collapsed", legend: str | None = None, tab: str | None = None):
    """`build_blueprint` for what `log_run` wrote (`LogInfo`) for a run with `params`."""
    return build_blueprint(prefixes=prefixes, exaggerate=info.exaggerate, exaggerate_turn=info.exaggerate_turn,
                           response_plot=response_plot, residuals=info.residuals, analytic=info.analytic,
                           scales=info.scales, size=info.size, drive_period_s=params.drive_period / params.omega1,
                           time_panel=time_panel, legend=legend, tab=tab)
