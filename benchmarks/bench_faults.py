"""Faults: SIGKILL a long recorded run at ten moments, `recover` what it left, and count.

For each moment a fresh run (paper preset, TAU_END, 32 samples per period) is recorded in a
child process that reports every block of samples the recorder has taken; the child is
killed with SIGKILL once a fraction of the run's samples were taken (the last moment: while
`finish` writes the closing records), then the `.part` is recovered. Printed: samples
computed (those the recorder had taken when the child died: the last count it printed), samples recovered, samples lost, whether the
recovered samples are bit-exact against a reference run, and whether at most one chunk
(`layout.CHUNK_SAMPLES`) was lost. Goal: at most one chunk lost at every moment.

    python benchmarks/bench_faults.py          # TAU_END=1.2e6 (5.9 M samples, 290 MB a run)
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
from pathlib import Path

TAU_END = float(os.environ.get("TAU_END", "1.2e6"))
FRACTIONS = (0.01, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.75, 0.9)  # of the run's samples; then "finishing"

CHILD = textwrap.dedent("""
    import sys
    from gyroviz.core.simulate import simulate
    from gyroviz.presets import get_preset
    from gyroviz.recording import Recorder
    params = get_preset("paper").params
    tau_end = float(sys.argv[2])
    with Recorder(sys.argv[1], "long", params=params, preset="paper",
                  solver={"tau_end": tau_end, "samples_per_period": 32}) as rec:
        print("open", flush=True)
        def cb(start, stop, tau, y):
            rec.on_samples(start, stop, tau, y)
            print(stop, flush=True)
        run = simulate(params, tau_end, callback=cb)
        print("finishing", flush=True)
        rec.finish(run, None)
        print("done", flush=True)
""")


def one(out: Path, when: float | str, n: int) -> int:
    """Record in a child, SIGKILL it once `when` x `n` samples were taken (or while it
    finishes); the samples the recorder had taken when it died."""
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(out), repr(TAU_END)], stdout=subprocess.PIPE, text=True)
    state = {"reported": 0}
    go = threading.Event()

    def read():
        for line in proc.stdout:
            line = line.strip()
            if line == "finishing" and when == "finishing":
                go.set()
            elif line.isdigit():
                state["reported"] = int(line)
                if when != "finishing" and state["reported"] >= when * n:
                    go.set()
        go.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    go.wait(900)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    reader.join(10)  # what it printed before it died is still in the pipe: the exact count
    return state["reported"]


def main() -> int:
    import numpy as np

    from gyroviz.core.simulate import simulate
    from gyroviz.errors import RecordingError
    from gyroviz.presets import get_preset
    from gyroviz.recording import layout, load, recover

    params = get_preset("paper").params
    ref = simulate(params, TAU_END)
    print(f"reference run: {len(ref):,} samples; chunk = {layout.CHUNK_SAMPLES:,} samples")
    print(f"{'kill at':>12} {'computed':>11} {'recovered':>11} {'lost':>8}  bit-exact  <= 1 chunk")
    ok_all = True
    for when in (*FRACTIONS, "finishing"):
        with tempfile.TemporaryDirectory(prefix="gyroviz-faults-") as d:
            out = Path(d)
            computed = one(out, when, len(ref))
            part = out / "long.mcap.part"
            try:
                got = load(recover(part)).run
                n = len(got)
                exact = all(np.array_equal(getattr(got, k).view(np.uint64), getattr(ref, k)[:n].view(np.uint64))
                            for k in ("tau", "phi", "dphi", "theta", "dtheta"))
            except RecordingError as exc:
                n, exact = 0, True
                if "nothing to recover" not in str(exc) and "holds no" not in str(exc):
                    print(f"  recover: {exc}")
                    exact = False
            lost = computed - n
            ok = exact and lost < layout.CHUNK_SAMPLES
            ok_all &= ok
            label = when if isinstance(when, str) else f"{when:.0%} of run"
            print(f"{label:>12} {computed:>11,} {n:>11,} {lost:>8,}  {'yes' if exact else 'NO':>9}  "
                  f"{'yes' if ok else 'NO':>9}")
    print(f"goal (at most one chunk lost at every moment, samples bit-exact): {'met' if ok_all else 'NOT met'}")
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
