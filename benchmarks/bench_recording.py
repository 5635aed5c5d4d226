"""Cost of recording the default run to MCAP, and of loading 10^6 samples back.

Targets (issue 6): writing <= 10 % of the simulation time of the default run (paper preset,
tau_end 4e5, ~2e6 samples); loading 10^6 samples <= 0.5 s. The machine is shared and
noisy, so each figure is a median over interleaved repetitions, with ratios against a
baseline measured in the same run: the bare simulation, and a bare read of the file.
"""

from __future__ import annotations

import shutil
import statistics as st
import sys
import tempfile
import time
from pathlib import Path

REPEAT = 5


def _record(out: Path, params, tau_end: float, name: str, envelope=None):
    """Record a run as `gyroviz run` does (the slow flow is computed beforehand and passed in)."""
    from gyroviz.core.simulate import simulate
    from gyroviz.recording import Recorder

    wall0 = time.perf_counter()
    c0 = time.thread_time()
    with Recorder(out, name, params=params, preset="paper",
                  solver={"tau_end": tau_end, "samples_per_period": 32}) as rec:
        spent = time.thread_time() - c0

        def callback(*a):
            nonlocal spent
            c0 = time.thread_time()
            rec.on_samples(*a)
            spent += time.thread_time() - c0

        run = simulate(params, tau_end, callback=callback)
        c0, w0 = time.thread_time(), time.perf_counter()
        rec.finish(run, envelope)
        spent += time.thread_time() - c0
        finish_wall = time.perf_counter() - w0
    return time.perf_counter() - wall0, spent, finish_wall, rec.path, run


def main() -> None:
    import numpy as np

    from gyroviz.core.simulate import simulate
    from gyroviz.core.slowflow import slow_flow
    from gyroviz.presets import get_preset
    from gyroviz.recording import load, mcapfile

    preset = get_preset("paper")
    params, tau_end = preset.params, preset.tau_end
    simulate(params, 1000.0)  # compile
    envelope = slow_flow(params, tau=np.arange(0.0, tau_end, params.drive_period))
    tmp = Path(tempfile.mkdtemp(prefix="gyroviz-bench-rec-", dir="."))
    try:
        base_wall, base_cpu, rec_wall, rec_cpu, fin_wall = [], [], [], [], []
        size = n = 0
        for k in range(REPEAT):
            c0, w0 = time.thread_time(), time.perf_counter()
            simulate(params, tau_end)
            base_wall.append(time.perf_counter() - w0)
            base_cpu.append(time.thread_time() - c0)
            wall, cpu, fin, path, run = _record(tmp, params, tau_end, f"w{k}", envelope)
            rec_wall.append(wall)
            rec_cpu.append(cpu)
            fin_wall.append(fin)
            size, n = path.stat().st_size, len(run)
            path.unlink()
        bw, rw, bc = st.median(base_wall), st.median(rec_wall), st.median(base_cpu)
        print(f"write: default run ({n:,} samples, {size / 1e6:.1f} MB), median of {REPEAT}")
        print(f"  simulate alone       {bw:.3f} s wall ({bc:.3f} s CPU)")
        print(f"  simulate + record    {rw:.3f} s wall -> +{(rw / bw - 1) * 100:.1f} % of the simulation")
        print(f"  recorder CPU on the simulating thread (open + callbacks + finish; CRC-32 by "
              f"{mcapfile.crc32.__module__}): {st.median(rec_cpu):.3f} s "
              f"= {st.median(rec_cpu) / bc * 100:.1f} % of the simulation CPU (target <= 10 %)")
        print(f"  finish (views, envelope, summary, fsync, rename): {st.median(fin_wall) * 1e3:.0f} ms wall")

        # loading 10^6 samples
        tau_m = (10**6 - 1) * params.drive_period / 32
        _, _, _, path, run = _record(tmp, params, tau_m, "load")
        loads, bare, lib = [], [], []
        for _ in range(REPEAT):
            w0 = time.perf_counter()
            with open(path, "rb") as f:
                f.read()
            bare.append(time.perf_counter() - w0)
            w0 = time.perf_counter()
            rec = load(path)
            loads.append(time.perf_counter() - w0)
            w0 = time.perf_counter()
            from mcap.reader import make_reader

            with open(path, "rb") as f:
                sum(len(m.data) for _, _, m in make_reader(f, validate_crcs=True).iter_messages())
            lib.append(time.perf_counter() - w0)
        assert len(rec.run) == len(run)
        lm, bm = st.median(loads), st.median(bare)
        print(f"load: {len(run):,} samples ({path.stat().st_size / 1e6:.1f} MB), median of {REPEAT}")
        print(f"  gyroviz.load (CRC checks, bit-exact Run)  {lm:.3f} s (target <= 0.5 s) = {lm / bm:.1f} x a bare read")
        print(f"  bare read of the file                     {bm:.3f} s")
        print(f"  mcap make_reader iter_messages, CRCs on   {st.median(lib):.3f} s (undecoded)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
