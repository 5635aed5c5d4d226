"""Peak memory of a recorded run against its length: in memory, streamed, and streamed with Rerun.

Each case runs in a fresh interpreter: `simulate` of the paper preset with a `Recorder` as its
callback, to MCAP, either keeping the whole run (``keep=True``, the `Run` returned) or
streaming it (``keep=False``: a fixed window of samples is held and given back behind the
recorder), and streamed through a Rerun sink as well (a `ViewStream` into an .rrd file, as
`gyroviz simulate --record --save X.rrd` does). The peak RSS (VmHWM) is printed for two run
lengths, with the growth per sample. Goal: a streamed run's peak does not depend on its
length (the growth between the two lengths under 5 % of the in-memory one) and stays under
600 MB; with the Rerun sink, whose data grows until the viewer's budgets are full (about
50 M samples), under 600 MB at the longer length (pass 9.8e6 for 50 M samples).

Usage: ``python benchmarks/bench_memory.py [SHORT_TAU LONG_TAU]`` (default 2e5 and 1.6e6:
about 1 M and 8 M samples at 32 per period).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

GOAL_MB = 600.0
_ROOT = str(Path(__file__).resolve().parent.parent)
_ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, (_ROOT, os.environ.get("PYTHONPATH"))))}
_WARM = "from gyroviz.core import dop853; from gyroviz.core.equations import MODELS; dop853.prepare(MODELS['cubic'])"
_CHILD = """
import json, sys, time
def hwm_kb():  # VmHWM: this program's own peak (ru_maxrss keeps the parent's across fork and exec)
    return next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:"))
from gyroviz.core.settings import SolverSettings
from gyroviz.core.simulate import simulate
from gyroviz.presets import get_preset
from gyroviz.recording import Recorder
out, tau_end, mode = sys.argv[1], float(sys.argv[2]), sys.argv[3]
params = get_preset("paper").params
settings = SolverSettings(tau_end)
if mode == "view":
    import rerun as rr
    from gyroviz.viewer.stream import ViewStream
base = hwm_kb()
t0 = time.perf_counter()
rrd = 0.0
with Recorder(out, f"m-{mode}", params=params, preset="paper", solver=settings) as rec:
    callback = rec.on_samples
    if mode == "view":
        stream = rr.RecordingStream("gyroviz-bench")
        stream.save(f"{out}/m.rrd")
        view = ViewStream(rr, stream, params, "cubic", settings.samples(params.drive_period), 32, k=50.0, kt=1.0,
                          max_points=200_000, max_transforms=1_000_000, then=callback)
        callback = view
    run = simulate(params, settings=settings, callback=callback, keep=mode == "memory", progress=False)
    path = rec.finish(run, None)
if mode == "view":
    view.finish(run)
    stream.flush()
    stream.disconnect()
    import os
    rrd = os.path.getsize(f"{out}/m.rrd") / 1e6
print(json.dumps({"samples": len(run), "peak_mb": hwm_kb() / 1024, "base_mb": base / 1024,
                  "s": time.perf_counter() - t0, "mcap_mb": path.stat().st_size / 1e6, "rrd_mb": rrd}))
"""
MODES = {"memory": "in memory", "stream": "streamed", "view": "+ Rerun"}


def measure(tau_end: float, mode: str, out: str) -> dict:
    p = subprocess.run([sys.executable, "-c", _CHILD, out, repr(tau_end), mode], env=_ENV,
                       check=True, capture_output=True, text=True)
    for f in Path(out).iterdir():
        f.unlink()
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    lengths = [float(x) for x in sys.argv[1:3]] or [2e5, 1.6e6]
    with tempfile.TemporaryDirectory(prefix="gyroviz-mem-") as tmp:
        subprocess.run([sys.executable, "-c", _WARM], env=_ENV,
                       check=True)
        res = {(mode, tau): measure(tau, mode, tmp) for tau in lengths for mode in MODES}
    print(f"{'mode':<10} {'samples':>11} {'peak RSS MB':>12} {'MCAP MB':>9} {'.rrd MB':>8} {'time s':>7}")
    for (mode, _tau), r in res.items():
        print(f"{MODES[mode]:<10} {r['samples']:>11,} {r['peak_mb']:>12.0f} {r['mcap_mb']:>9.0f} "
              f"{r['rrd_mb']:>8.0f} {r['s']:>7.1f}")
    growth = {}
    for mode in MODES:
        a, b = res[mode, lengths[0]], res[mode, lengths[1]]
        growth[mode] = (b["peak_mb"] - a["peak_mb"]) * 2**20 / (b["samples"] - a["samples"])
        print(f"{MODES[mode]}: {growth[mode]:.1f} bytes of peak RSS per sample")
    long = res["stream", lengths[1]]["peak_mb"]
    bounded = growth["stream"] < 0.05 * growth["memory"] and long <= GOAL_MB
    print(f"streamed: peak independent of the length (growth < 5 % of in-memory) and <= {GOAL_MB:g} MB: "
          f"{'met' if bounded else 'NOT met'}")
    # The viewer's data is bounded by its budgets (plotted points, poses, strobe poses), which a
    # run fills up to about 50 M samples, and one row per drive period for the beat and the
    # envelope (about 2 bytes a sample): its goal is the peak at the longer length.
    view = res["view", lengths[1]]
    print(f"+ Rerun: peak <= {GOAL_MB:g} MB at {view['samples'] / 1e6:.1f} M samples: "
          f"{'met' if view['peak_mb'] <= GOAL_MB else 'NOT met'} ({view['peak_mb']:.0f} MB)")
    at50 = res["memory", lengths[1]]["peak_mb"] + growth["memory"] * (50e6 - res["memory", lengths[1]]["samples"]) / 2**20
    print(f"in memory at 50 M samples: about {at50:.0f} MB (extrapolated)")


if __name__ == "__main__":
    main()
