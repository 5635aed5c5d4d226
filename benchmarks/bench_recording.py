"""Cost of recording the default run to MCAP, and of loading 10^6 samples back.

Targets (issue 6): writing <= 10 % of the simulation time of the default run (paper preset,
tau_end 4e5, ~2e6 samples); loading 10^6 samples <= 0.5 s. The machine is shared and
noisy, so each figure is a median over interleaved repetitions, with ratios against a
baseline measured in the same run: the bare simulation, and a bare read of the file.
The recorder works on a helper thread beside the integration (`simulate`'s callback), so
its cost in wall time is less than its work; both are printed, and the machine's CPU.
"""

from __future__ import annotations

import os
import shutil
import statistics as st
import sys
import tempfile
import time
from pathlib import Path

REPEAT = int(os.environ.get("REPEAT", 10))  # pairs; the loads are timed LOAD_REPEAT times
COMPRESSION = os.environ.get("COMPRESSION", "")  # MCAP chunk compression of the recorder: "", "zstd", "lz4"
LOAD_REPEAT = 5


def _busy() -> float:
    """CPU seconds the whole machine has spent busy (user, system, interrupts): the kernel's
    write-back of the page cache runs in kernel threads, outside the process. NaN off Linux."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:8]]
    except OSError:
        return float("nan")
    return (v[0] + v[1] + v[2] + v[5] + v[6]) / os.sysconf("SC_CLK_TCK")


def _record(out: Path, params, tau_end: float, name: str, envelope=None):
    """Record a run as `gyroviz run` does (the slow flow is computed beforehand and passed in).

    Returns the wall time, the wall time of `finish`, the path and the run.
    """
    from gyroviz.core.simulate import simulate
    from gyroviz.recording import Recorder

    wall0 = time.perf_counter()
    with Recorder(out, name, params=params, preset="paper", compression=COMPRESSION,
                  solver={"tau_end": tau_end, "samples_per_period": 32}) as rec:
        run = simulate(params, tau_end, callback=rec.on_samples)
        w0 = time.perf_counter()
        rec.finish(run, envelope)
        finish_wall = time.perf_counter() - w0
    return time.perf_counter() - wall0, finish_wall, rec.path, run


def _replay(out: Path, run, name: str, envelope) -> float:
    """Wall time of recording an already computed run, block by block on this thread: what
    the recorder would add to the run if it did not work beside the integration."""
    import numpy as np

    from gyroviz.core.simulate import CHUNK
    from gyroviz.recording import Recorder

    y = np.stack([run.phi, run.dphi, run.theta, run.dtheta])
    w0 = time.perf_counter()
    with Recorder(out, name, params=run.params, preset="paper", compression=COMPRESSION,
                  solver={"tau_end": float(run.tau[-1]), "samples_per_period": 32}) as rec:
        for s in range(0, len(run), CHUNK):
            rec.on_samples(s, min(s + CHUNK, len(run)), run.tau, y)
        rec.finish(run, envelope)
    wall = time.perf_counter() - w0
    rec.path.unlink()
    return wall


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
        base_wall, base_busy, rec_wall, rec_busy, fin_wall, alone = [], [], [], [], [], []
        size = n = 0
        for k in range(REPEAT):
            for which in ("base", "record")[:: 1 if k % 2 else -1]:  # ABBA: drifts cancel in the pairs
                b0 = _busy()
                if which == "base":
                    w0 = time.perf_counter()
                    run = simulate(params, tau_end)
                    base_wall.append(time.perf_counter() - w0)
                    base_busy.append(_busy() - b0)
                    continue
                wall, fin, path, run = _record(tmp, params, tau_end, f"w{k}", envelope)
                rec_busy.append(_busy() - b0)
                rec_wall.append(wall)
                fin_wall.append(fin)
                size, n = path.stat().st_size, len(run)
                path.unlink()
            alone.append(_replay(tmp, run, f"r{k}", envelope))
        bw = st.median(base_wall)
        extra = st.median([r - b for r, b in zip(rec_wall, base_wall)])
        busy = st.median([r - b for r, b in zip(rec_busy, base_busy)])
        print(f"write: default run ({n:,} samples, {size / 1e6:.1f} MB, chunk compression "
              f"{COMPRESSION or 'none'}), median of {REPEAT} ABBA pairs")
        print(f"  simulate alone       {bw:.3f} s wall")
        print(f"  simulate + record    {st.median(rec_wall):.3f} s wall (ratio of the medians "
              f"{(st.median(rec_wall) / bw - 1) * 100:+.1f} %)")
        print(f"  writing costs        {extra * 1e3:+.0f} ms wall = {extra / bw * 100:+.1f} % of the simulation "
              f"(target <= 10 %)")
        print(f"    pairs: {' '.join(f'{(r / b - 1) * 100:+.0f}%' for r, b in zip(rec_wall, base_wall))}")
        print(f"  machine CPU, kernel write-back included: {busy * 1e3:+.0f} ms "
              f"= {busy / st.median(base_busy) * 100:+.1f} % of the simulation's")
        print(f"  the recorder's own work, one thread, no simulation (CRC-32 by {mcapfile.crc32.__module__}): "
              f"{st.median(alone) * 1e3:.0f} ms = {st.median(alone) / bw * 100:.1f} %")
        print(f"  finish (last samples, envelope, summary, fsync, rename): {st.median(fin_wall) * 1e3:.0f} ms wall")

        # loading 10^6 samples
        tau_m = (10**6 - 1) * params.drive_period / 32
        _, _, path, run = _record(tmp, params, tau_m, "load")
        loads, bare, lib = [], [], []
        for _ in range(LOAD_REPEAT):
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
        print(f"load: {len(run):,} samples ({path.stat().st_size / 1e6:.1f} MB), median of {LOAD_REPEAT}")
        print(f"  gyroviz.load (CRC checks, bit-exact Run)  {lm:.3f} s (target <= 0.5 s) = {lm / bm:.1f} x a bare read")
        print(f"  bare read of the file                     {bm:.3f} s")
        print(f"  mcap make_reader iter_messages, CRCs on   {st.median(lib):.3f} s (undecoded)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
