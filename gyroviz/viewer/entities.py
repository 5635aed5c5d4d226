"""Entity paths of a logged run: one place, so the logger, the blueprint and the tests agree.

Tree (right-handed world, z up)::

    world                       ViewCoordinates RIGHT_HAND_Z_UP, exaggeration label
    └── substrate               Transform3D: Omega_z t about z (x K_turn), axes
        ├── mesh, anchors       static meshes, fixed to the substrate
        └── gimbal              Transform3D: phi about x (x K), axes
            ├── mesh
            └── plate           Transform3D: theta about the gimbal's y (x K), axes
                └── mesh
    plots/phi/{phi, envelope}                drive angle, slow-flow envelope +-a1 (scaled, see LogInfo.scales)
    plots/theta/{theta, envelope}            sense angle, +-a2
    plots/rates/{dphi, dtheta}
    plots/energy/{drive, sense}              mode energies T+V: the exchange
    plots/energy_parts/{kin_drive, pot_drive, kin_sense, pot_sense}
    plots/residual/{delta1, delta2}          log10 of max |Delta| per drive period
    plots/error/{phi, theta}                 max |phi_(30) - phi|, |theta_(31) - theta| per period (--analytic)
    response/...                frequency-response branches (2D view), operating point
    summary                     markdown: parameters and run summary

`prefix` (e.g. "/a", "/b" for `gyroviz compare`) is put in front of every path.
"""

from __future__ import annotations

WORLD = "world"
SUBSTRATE = f"{WORLD}/substrate"
GIMBAL = f"{SUBSTRATE}/gimbal"
PLATE = f"{GIMBAL}/plate"
BODIES = {"substrate": SUBSTRATE, "gimbal": GIMBAL, "plate": PLATE}
# meshes fixed to each body frame; "anchors" sit on the substrate
MESHES = {"substrate": f"{SUBSTRATE}/mesh", "anchors": f"{SUBSTRATE}/anchors",
          "gimbal": f"{GIMBAL}/mesh", "plate": f"{PLATE}/mesh"}
LABEL = f"{WORLD}/label"

PLOTS = "plots"
PHI = f"{PLOTS}/phi"
THETA = f"{PLOTS}/theta"
RATES = f"{PLOTS}/rates"
ENERGY = f"{PLOTS}/energy"
ENERGY_PARTS = f"{PLOTS}/energy_parts"
RESIDUAL = f"{PLOTS}/residual"
ERROR = f"{PLOTS}/error"
RESPONSE = "response"
SUMMARY = "summary"

# plotted series: entity -> (label, unit of the run's arrays; the logged values are scaled to the
# panel's unit, `gyroviz.viewer.plots.Scales`)
SERIES = {
    f"{PHI}/phi": ("φ", "rad"),
    f"{THETA}/theta": ("θ", "rad"),
    f"{RATES}/dphi": ("dφ/dτ", "rad"),
    f"{RATES}/dtheta": ("dθ/dτ", "rad"),
    f"{ENERGY}/drive": ("drive T₁+V₁", "I0 ω1²"),
    f"{ENERGY}/sense": ("sense T₂+V₂", "I0 ω1²"),
    f"{ENERGY_PARTS}/kin_drive": ("T₁ drive kinetic", "I0 ω1²"),
    f"{ENERGY_PARTS}/pot_drive": ("V₁ drive potential", "I0 ω1²"),
    f"{ENERGY_PARTS}/kin_sense": ("T₂ sense kinetic", "I0 ω1²"),
    f"{ENERGY_PARTS}/pot_sense": ("V₂ sense potential", "I0 ω1²"),
    f"{RESIDUAL}/delta1": ("log₁₀ max|Δ₁| per period", ""),
    f"{RESIDUAL}/delta2": ("log₁₀ max|Δ₂| per period", ""),
}
# the error of the analytic solution (30)-(31), with --analytic: entity -> (label, unit)
ERRORS = {
    f"{ERROR}/phi": ("max |φ₍₃₀₎ − φ| per period", "rad"),
    f"{ERROR}/theta": ("max |θ₍₃₁₎ − θ| per period", "rad"),
}
# envelope entity -> (legend name, what it is). +a and -a share the one name, so they share one
# legend entry and one hover label
ENVELOPES = {f"{PHI}/envelope": ("±a₁", "envelope of φ"), f"{THETA}/envelope": ("±a₂", "envelope of θ")}

TIMELINE_T = "t"          # duration timeline: physical seconds, t = tau / omega1
TIMELINE_SAMPLE = "sample"  # sequence timeline: output sample index


def join(prefix: str, path: str) -> str:
    """`path` under `prefix` ("/" or "" for none), as an absolute entity path."""
    prefix = prefix.strip("/")
    return f"/{prefix}/{path}" if prefix else f"/{path}"
