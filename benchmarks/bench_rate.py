"""The cost of a rate profile over a constant rate, per right-hand-side evaluation.

The paper preset, 3000 drive periods, rtol 1e-10: the constant-rate integrator against the
profile integrator with a constant profile (the same steps), a smooth step and a sine rate
(their own steps), pair by pair in this one process. The figure is the median ratio of the
time per evaluation (elapsed / nfev); the goal is <= 1.3.
"""

from __future__ import annotations

import statistics

from gyroviz import preset, simulate
from gyroviz.core.rate import RateProfile

PERIODS, PAIRS, GOAL = 3000, 21, 1.3


def _per_eval(p, span, model, rate):
    run = simulate(p, span, model=model, progress=False, rate=rate)
    return run.stats.elapsed_s / run.stats.nfev, run.stats.nfev


def main() -> None:
    p = preset("paper")
    span = PERIODS * p.drive_period
    wz = p.omega_z
    profiles = {
        "constant profile": RateProfile.constant(wz),
        "smooth step": RateProfile.step(0.0, wz, rise=span / 4, tau0=span / 8),
        "sine": RateProfile.sine(wz, 2 * 3.141592653589793 * 5 / span, w0=0.5 * wz),
    }
    met = True
    for model in ("cubic", "exact"):
        _per_eval(p, span, model, None)
        for rate in profiles.values():
            _per_eval(p, span, model, rate)  # compile or load outside the timings
        for name, rate in profiles.items():
            base, prof = [], []
            for i in range(PAIRS):
                order = ((None, base), (rate, prof)) if i % 2 == 0 else ((rate, prof), (None, base))
                for r, sink in order:
                    sink.append(_per_eval(p, span, model, r)[0])
            ratios = sorted(b / a for a, b in zip(base, prof))
            med = statistics.median(ratios)
            met = met and med <= GOAL
            print(f"  {model:5} {name:<17} constant {statistics.median(base) * 1e9:6.1f} ns/eval  profile "
                  f"{statistics.median(prof) * 1e9:6.1f} ns/eval  ratio {med:5.3f} (quartiles "
                  f"{ratios[len(ratios) // 4]:.3f}-{ratios[3 * len(ratios) // 4]:.3f}, {PAIRS} pairs)")
    print(f"rate-profile goal (<= {GOAL}x per evaluation): {'met' if met else 'NOT met'}")


if __name__ == "__main__":
    main()
