"""The default layout, built in code, in three columns: the 3D device large; the angles with
their envelopes, the energies and the residuals (with the energy parts and rates in tabs),
stacked so their time axes line up; the frequency response and the summary.
"""

from __future__ import annotations

from typing import Sequence

from gyroviz.viewer import entities as E
from gyroviz.viewer import response


def build_blueprint(*, prefixes: Sequence[str] = ("/",), exaggerate: float | None = None,
                    exaggerate_turn: float | None = None, response_plot: bool = True,
                    residuals: bool = True, drive_period_s: float | None = None, size: float = 1.4,
                    time_panel: str = "collapsed"):
    """The default `rerun.blueprint.Blueprint` of one run (or of several, for `compare`).

    Parameters
    ----------
    prefixes : sequence of str
        Entity-path prefix of each run; each gets its own 3D view, the plots overlay them.
    exaggerate, exaggerate_turn : float, optional
        Shown in the 3D view's title.
    response_plot, residuals : bool
        Include the frequency-response and residual views.
    drive_period_s : float, optional
        One drive period in seconds: sets the playback speed so that a period lasts ~2 s.
    size : float
        Size of the device in scene units (mm, `LogInfo.size`), to place the camera.
    time_panel : {"collapsed", "expanded", "hidden"}
        State of the time panel.
    """
    import rerun.blueprint as rrb

    def under(path: str) -> list[str]:
        return [f"{E.join(p, path)}/**" for p in prefixes]

    title = "device 3D"
    if exaggerate is not None:
        title += f" · φ, θ ×{exaggerate:g}"
    if exaggerate_turn is not None:
        title += f" · Ω_z·t ×{exaggerate_turn:g}"
    eye = rrb.EyeControls3D(position=[1.05 * size, -1.3 * size, 0.95 * size], look_target=[0.0, 0.0, -0.06 * size],
                            eye_up=[0.0, 0.0, 1.0])
    views3d = [rrb.Spatial3DView(origin=E.join(p, E.WORLD), name=title if len(prefixes) == 1 else f"{title} {p}",
                                 background=(22, 24, 30), eye_controls=eye,
                                 line_grid=rrb.LineGrid3D(visible=False))
               for p in prefixes]
    three_d = views3d[0] if len(views3d) == 1 else rrb.Vertical(*views3d)

    def plot(name: str, path: str, legend=True):
        return rrb.TimeSeriesView(name=name, origin="/", contents=under(path),
                                  plot_legend=rrb.PlotLegend(corner="RightTop", visible=legend))

    angles = [plot("φ drive angle (rad) · ±a₁ envelope", E.PHI), plot("θ sense angle (rad) · ±a₂ envelope", E.THETA)]
    energy = plot("energy (I0 ω1²): drive ↔ sense exchange", E.ENERGY)
    lower = rrb.Tabs(*([plot("residuals of (30)-(31) in (9)-(10): log₁₀ max|Δ| per period", E.RESIDUAL)]
                       if residuals else []),
                     plot("kinetic T and potential V energy", E.ENERGY_PARTS),
                     plot("rates dφ/dτ, dθ/dτ", E.RATES))
    side = []
    if response_plot:
        x_range, y_range = response.bounds()
        side.append(rrb.Spatial2DView(name="frequency response a(σ) · operating point", origin="/",
                                      contents=under(E.RESPONSE),
                                      visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range),
                                      background=(22, 24, 30)))
    # one document per view: Rerun 0.41 shows only one text document in a TextDocumentView
    texts = [rrb.TextDocumentView(name="summary & parameters" if len(prefixes) == 1 else f"summary {p.rsplit('/', 1)[-1]}",
                                  origin=E.join(p, E.SUMMARY)) for p in prefixes]
    side.append(texts[0] if len(texts) == 1 else rrb.Tabs(*texts))
    # columns in the order of the issue: the 3D view large, the angles with their envelopes,
    # energies, residuals (time axes stacked), then the response and the parameters
    plots = rrb.Vertical(*angles, energy, lower, row_shares=[1, 1, 1, 1])
    right = rrb.Vertical(*side, row_shares=[1, 1][: len(side)])
    from gyroviz.viewer.motion import PLAYBACK_SPEED, TIMELINE_STROBE
    return rrb.Blueprint(
        rrb.Horizontal(three_d, plots, right, column_shares=[5, 4, 3]),
        rrb.TimePanel(timeline=TIMELINE_STROBE, playback_speed=PLAYBACK_SPEED, play_state="paused", state=time_panel),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        collapse_panels=False,
    )
