"""gyroviz.explore: the time from a control change to the preview and to the full run in view.

Paper preset, its whole run (tau 0 ... 4e5, 16 samples per drive period in the explorer).
Each round moves sigma to a new value and waits for the preview (slow flow and response
logged and flushed to the viewer's sink) and for the full run (integrated, logged, flushed).
The viewer is a memory sink: what the notebook widget receives, minus the browser.

Baseline, interleaved with the rounds: the same work done by hand, one step after the other
(slow flow + frequency response, then simulate + log_run at the CLI's budgets), as `gyroviz
run` does it. Medians and ratios are printed.

    PYTHONPATH=. python benchmarks/bench_explore.py [--rounds 7]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from gyroviz import preset, simulate
from gyroviz.explorer import Explorer, Settings, log_preview, log_state, preview


class MemoryViewer:
    def add_recording(self, rec) -> None:
        rec.memory_recording()

    def set_active_recording(self, recording_id: str) -> None:
        pass


def by_hand(params, tau_end: float) -> tuple[float, float]:
    """(preview s, full s) of the work done in sequence with the batch budgets."""
    import rerun as rr

    from gyroviz.viewer.log import MAX_POINTS, MAX_TRANSFORMS

    t0 = time.perf_counter()
    rec = rr.RecordingStream("gyroviz", make_default=False, make_thread_default=False)
    rec.memory_recording()
    pv = preview(Settings(params, "cubic", tau_end))
    log_preview(rec, pv, name="baseline")
    rec.flush()
    t1 = time.perf_counter()
    run = simulate(params, tau_end, samples_per_period=16, progress=False)
    log_state(rec, run, pv.envelope, pv.branches, name="baseline", max_points=MAX_POINTS,
              max_transforms=MAX_TRANSFORMS)
    rec.flush()
    return t1 - t0, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    p = preset("paper")
    e = Explorer("paper", viewer=MemoryViewer())
    first = e.wait("full", 1, timeout=600)
    print(f"first state (imports, compiled code from numba's cache): {first.latency_s:.2f} s")
    by_hand(p, 4.0e5)  # warm
    sigmas = np.linspace(-2e-4, 2e-4, args.rounds)
    pre, full, base_pre, base_full = [], [], [], []
    for s in sigmas:
        g = e.update(sigma=float(s))
        a, b = e.wait("preview", g), e.wait("full", g, timeout=600)
        if a.kind != "preview" or b.kind != "full":
            raise SystemExit(f"sigma={s:g}: {a.message} / {b.message}")
        pre.append(a.latency_s)
        full.append(b.latency_s)
        bp, bf = by_hand(p.replace(sigma=float(e.sliders["sigma"].value)), 4.0e5)
        base_pre.append(bp)
        base_full.append(bf)
    e.close()
    m = statistics.median
    print(f"paper preset, {args.rounds} control changes (sigma), medians:")
    print(f"  control change -> preview in view:   {m(pre) * 1e3:7.0f} ms  (by hand: slow flow + response "
          f"logged {m(base_pre) * 1e3:.0f} ms; ratio {m(pre) / m(base_pre):.2f})")
    print(f"  control change -> full run in view:  {m(full):7.2f} s   (by hand at the CLI budgets "
          f"{m(base_full):.2f} s; ratio {m(full) / m(base_full):.2f})")
    print(f"  preview / full: {m(pre) / m(full):.3f}")


if __name__ == "__main__":
    main()
