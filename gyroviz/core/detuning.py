"""Which detuning window holds a run's resonance: where its frequency response is worth drawing."""

from __future__ import annotations

from gyroviz.core.params import Params

HALF_WIDTHS = 4.0  # the window spans +-HALF_WIDTHS x the widest of the linewidth, splitting and shift


def detuning_window(params: Params, peak: float = 0.0) -> tuple[float, float]:
    """(sigma_lo, sigma_hi) around the resonance that also holds the run's own sigma.

    The scale s = max(c1, c2, |omega_z|, 3/8 |alpha1| a^2) is the widest of the linewidth, the
    Coriolis splitting of the two modes and the softening shift of the backbone at amplitude
    `peak`; the window is +-4 s around the backbone-shifted resonance -3/16 alpha1 a^2, widened
    to keep sigma at least s inside it. At 4 s a Lorentzian response has fallen to about 1/4
    of its peak, so the curves fill the plot instead of leaving its upper corners empty.
    """
    a = peak
    s = max(params.c1, params.c2, abs(params.omega_z), 0.375 * abs(params.alpha1) * a * a, 1e-9)
    centre = -0.375 * params.alpha1 * a * a / 2
    lo, hi = centre - HALF_WIDTHS * s, centre + HALF_WIDTHS * s
    return min(lo, params.sigma - s), max(hi, params.sigma + s)
