"""Peak memory of a recorded run against its length: in memory, and streamed.

Each case runs in a fresh interpreter: `simulate` of the paper preset with a `Recorder` as its
callback, to MCAP, either keeping the whole run (``keep=True``, the `Run` returned) or
streaming it (``keep=False``: a fixed window of samples is held and given back behind the
recorder). The peak RSS (``resource.getrusage``) is printed for two run lengths, with the
growth per sample. Goal: a streamed run's peak does not depend on its length (the growth
between the two lengths under 5 % of the in-memory one) and stays under 600 MB.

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
out, tau_end, keep = sys.argv[1], float(sys.argv[2]), sys.argv[3] == "1"
params = get_preset("paper").params
settings = SolverSettings(tau_end)
base = hwm_kb()
t0 = time.perf_counter()
with Recorder(out, f"m{int(keep)}", params=params, preset="paper", solver=settings) as rec:
    run = simulate(params, settings=settings, callback=rec.on_samples, keep=keep, progress=False)
    path = rec.finish(run, None)
print(json.dumps({"samples": len(run), "peak_mb": hwm_kb() / 1024,
                  "base_mb": base / 1024, "s": time.perf_counter() - t0, "mcap_mb": path.stat().st_size / 1e6}))
"""


def measure(tau_end: float, keep: bool, out: str) -> dict:
    p = subprocess.run([sys.executable, "-c", _CHILD, out, repr(tau_end), "1" if keep else "0"], env=_ENV,
                       check=True, capture_output=True, text=True)
    for f in Path(out).iterdir():
        f.unlink()
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    lengths = [float(x) for x in sys.argv[1:3]] or [2e5, 1.6e6]
    with tempfile.TemporaryDirectory(prefix="gyroviz-mem-") as tmp:
        subprocess.run([sys.executable, "-c", _WARM], env=_ENV,
                       check=True)
        res = {(keep, tau): measure(tau, keep, tmp) for tau in lengths for keep in (True, False)}
    print(f"{'mode':<10} {'samples':>11} {'peak RSS MB':>12} {'MCAP MB':>9} {'time s':>7}")
    for (keep, _tau), r in res.items():
        print(f"{'in memory' if keep else 'streamed':<10} {r['samples']:>11,} {r['peak_mb']:>12.0f} "
              f"{r['mcap_mb']:>9.0f} {r['s']:>7.1f}")
    growth = {}
    for keep in (True, False):
        a, b = res[keep, lengths[0]], res[keep, lengths[1]]
        growth[keep] = (b["peak_mb"] - a["peak_mb"]) * 2**20 / (b["samples"] - a["samples"])
        print(f"{'in memory' if keep else 'streamed'}: {growth[keep]:.1f} bytes of peak RSS per sample")
    long = res[False, lengths[1]]["peak_mb"]
    bounded = growth[False] < 0.05 * growth[True] and long <= GOAL_MB
    print(f"streamed peak independent of the length (growth < 5 % of in-memory) and <= {GOAL_MB:g} MB: "
          f"{'met' if bounded else 'NOT met'}; at 50 M samples: about "
          f"{long + growth[False] * (50e6 - res[False, lengths[1]]['samples']) / 2**20:.0f} MB streamed, "
          f"{res[True, lengths[1]]['peak_mb'] + growth[True] * (50e6 - res[True, lengths[1]]['samples']) / 2**20:.0f}"
          " MB in memory (extrapolated)")


if __name__ == "__main__":
    main()
