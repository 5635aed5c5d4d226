"""Study execution: full-model points per second on Dask, threads vs processes, 1 vs 2 workers.

The same points (paper-small-damping, sigma x c, the full cubic model from rest to a fixed
tau_end) are run by: a plain loop of `compute_batch` (the baseline), the study runner without
Dask (the loop plus the Zarr writes), and Dask local clusters of 1 and 2 threads (one process)
and 1 and 2 processes (one thread each). Each cluster is started and warmed (compiled code
loaded in every worker) before its timing and closed after it, so no idle cluster takes CPU
from the one being timed; the timings interleave the configurations, forwards and backwards in
turn, over several rounds, and medians are reported. Goals: 2 workers >= 1.8x one,
and the 1-worker cluster at most 5 % slower than the plain loop. Cluster start-up is reported
on its own.

Two figures do not depend on what else runs on the machine: the CPU time of a point inside the
compiled integrator (which runs without the GIL) and outside it (Python and numpy), which
bound the speed-up of threads by Amdahl's law. The speed-up itself does: while other processes
use the second core, two workers cannot run twice as fast, so the benchmark measures the CPU
time other processes took during each configuration's runs and says when the machine was busy.

    python benchmarks/bench_study.py [--points N] [--tau-end T] [--rounds R]
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import statistics
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import psutil

import gyroviz
from gyroviz.core import dop853, period_projection
from gyroviz.core.parallel import close, connect
from gyroviz.core.study import Solver, StudySpec, compute_batch, parse_axis
from gyroviz.study.runner import run_study

SPEEDUP_GOAL, OVERHEAD_GOAL = 1.8, 0.05
BUSY_CORES = 0.15  # other processes using more than this (cores, on average) make the figures unreliable


def make_spec(points: int, tau_end: float) -> StudySpec:
    n_c = 2
    n_s = max(1, points // n_c)
    return StudySpec(gyroviz.preset("paper-small-damping"),
                     (parse_axis(f"sigma=-2e-4:2e-4:{n_s}"), parse_axis(f"c=2.5e-5:4e-5:{n_c}")),
                     ("transient",), Solver(tau_end=tau_end, run_on=0), preset="paper-small-damping")


def cpu_split(spec: StudySpec, points: int) -> tuple[float, float]:
    """Thread CPU seconds per point in all, and inside the compiled code that runs without the
    GIL (the integrator and the per-period envelope)."""
    inside = [0.0]
    patched = [(dop853, "integrate"), (period_projection, "project")]
    real = [getattr(m, name) for m, name in patched]

    def timing(fn):
        def timed(*a, **k):
            t0 = time.thread_time()
            try:
                return fn(*a, **k)
            finally:
                inside[0] += time.thread_time() - t0
        return timed

    for (m, name), fn in zip(patched, real):
        setattr(m, name, timing(fn))  # their callers look them up in the module
    try:
        t0 = time.thread_time()
        for i in range(points):
            compute_batch(spec, [i])
        whole = time.thread_time() - t0
    finally:
        for (m, name), fn in zip(patched, real):
            setattr(m, name, fn)
    return whole / points, inside[0] / points


class Load:
    """CPU seconds the whole machine spent busy, less those of this process and its children
    (the Dask worker processes): what other processes took."""

    def __init__(self) -> None:
        self.me = psutil.Process()

    def ours(self) -> float:
        total = 0.0
        for p in [self.me, *self.me.children(recursive=True)]:
            try:
                t = p.cpu_times()
                total += t.user + t.system
            except psutil.Error:
                pass
        return total

    def sample(self) -> tuple[float, float]:
        t = psutil.cpu_times()
        busy = t.user + t.nice + t.system + t.irq + t.softirq + getattr(t, "steal", 0.0)
        return busy, self.ours()

    @staticmethod
    def others(a: tuple[float, float], b: tuple[float, float]) -> float:
        return max((b[0] - a[0]) - (b[1] - a[1]), 0.0)


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=32)
    ap.add_argument("--tau-end", type=float, default=2e5)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    logging.getLogger("distributed").setLevel(logging.ERROR)
    spec = make_spec(args.points, args.tau_end)
    n = spec.npoints
    idx = np.arange(n)
    compute_batch(spec, [0])  # compile / load the cache here
    warm = Path(tempfile.mkdtemp(prefix="bench_study-warm-"))
    run_study(make_spec(2, 2e3), warm / "w.zarr", workers=0, progress=False)  # import xarray and zarr
    shutil.rmtree(warm, ignore_errors=True)
    whole, inside = cpu_split(spec, min(n, 6))
    serial = 1.0 - inside / whole
    tmp = Path(tempfile.mkdtemp(prefix="bench_study-"))
    clusters = {"threads-1": (False, 1), "threads-2": (False, 2), "processes-1": (True, 1), "processes-2": (True, 2)}
    startup: dict[str, list[float]] = {k: [] for k in clusters}

    def start(name: str):
        # one cluster at a time: an idle one still spends CPU (event loops, heartbeats) that
        # the one being timed would lose
        procs, k = clusters[name]
        t0 = time.perf_counter()
        c = connect(None, k, procs)  # the local cluster `gyroviz study` starts
        c.run(lambda: compute_batch(spec.to_dict(), [0]) and None)  # warm every worker
        startup[name].append(time.perf_counter() - t0)
        return c

    load = Load()
    runs = 0

    cpu: dict[str, list[float]] = {"loop": [], "pool-2": []}

    def point(name: str, i: int) -> None:
        t0 = time.thread_time()
        compute_batch(spec, [i])
        cpu[name].append(time.thread_time() - t0)  # list.append is atomic

    def timed(name: str) -> tuple[float, float, float]:
        nonlocal runs
        runs += 1
        out = tmp / f"r{runs}.zarr"
        client = start(name) if name in clusters else None
        before = load.sample()
        t0 = time.perf_counter()
        if name == "loop":
            for i in idx:
                point(name, int(i))
        elif name == "pool-2":  # no Dask, no store: the best any executor can do on these cores
            with ThreadPoolExecutor(2) as pool:
                list(pool.map(lambda i: point(name, int(i)), idx))
        elif name == "runner-loop":
            run_study(spec, out, workers=0, progress=False)
        else:
            run_study(spec, out, client=client, progress=False)
        dt = time.perf_counter() - t0
        after = load.sample()
        if client is not None:
            close(client)
        shutil.rmtree(out, ignore_errors=True)
        return dt, Load.others(before, after) / dt, after[1] - before[1]

    names = ["loop", "pool-2", "runner-loop", "threads-1", "threads-2", "processes-1", "processes-2"]
    times: dict[str, list[float]] = {k: [] for k in names}
    others: dict[str, list[float]] = {k: [] for k in names}
    ours: dict[str, list[float]] = {k: [] for k in names}
    for r in range(args.rounds):
        for name in (names if r % 2 == 0 else names[::-1]):
            dt, other, mine = timed(name)
            times[name].append(dt)
            others[name].append(other)
            ours[name].append(mine)
    shutil.rmtree(tmp, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"bench_study: {n} full-model points (cubic, tau_end {args.tau_end:g}, spp 8), {args.rounds} rounds, "
          f"{os.cpu_count()} cores")
    print(f"per point (thread CPU time, whatever the load): {1e3 * whole:.1f} ms, of which {1e3 * inside:.1f} ms in "
          f"compiled code without the GIL (integrator, envelope) and {1e3 * (whole - inside):.2f} ms outside "
          f"({100 * serial:.1f} %); Amdahl bound for 2 threads: {1 / (serial + (1 - serial) / 2):.2f}x")
    cpu_med = {k: statistics.median(v) for k, v in ours.items()}
    print(f"{'configuration':>14}  {'median s':>9}  {'points/s':>9}  {'vs loop':>8}  {'CPU s':>6}  {'others':>7}  runs (s)")
    for k in names:
        print(f"{k:>14}  {med[k]:9.3f}  {n / med[k]:9.3f}  {med['loop'] / med[k]:7.2f}x  {cpu_med[k]:6.2f}  "
              f"{statistics.median(others[k]):6.2f}c  " + " ".join(f"{t:.2f}" for t in times[k]))
    print("(CPU s: CPU time of this process and its workers, whatever the load; others: cores other "
          "processes used meanwhile)")
    busy = max(statistics.median(v) for v in others.values())
    for mode in ("threads", "processes"):
        sp = med[f"{mode}-1"] / med[f"{mode}-2"]
        sp_rounds = statistics.median(a / b for a, b in zip(times[f"{mode}-1"], times[f"{mode}-2"]))
        # the round in which other processes took least from this pair
        busy_r = [max(a, b) for a, b in zip(others[f"{mode}-1"], others[f"{mode}-2"])]
        q = int(np.argmin(busy_r))
        sp_quiet = times[f"{mode}-1"][q] / times[f"{mode}-2"][q]
        ov = med[f"{mode}-1"] / med["loop"] - 1
        print(f"{mode:>10}: speed-up 2 vs 1 worker {sp:.2f}x (median of the rounds' ratios {sp_rounds:.2f}x, "
              f"{sp_quiet:.2f}x in the quietest round, others {busy_r[q]:.2f} cores; "
              f"goal >= {SPEEDUP_GOAL}x: {verdict(sp >= SPEEDUP_GOAL)}), overhead of 1 worker vs the loop "
              f"{100 * ov:+.1f} % (goal <= {100 * OVERHEAD_GOAL:.0f} %: {verdict(ov <= OVERHEAD_GOAL)}), "
              f"start-up {statistics.median(startup[mode + '-1']):.2f} s / "
              f"{statistics.median(startup[mode + '-2']):.2f} s; CPU time against the loop "
              f"{100 * (cpu_med[mode + '-1'] / cpu_med['loop'] - 1):+.1f} % (1 worker), "
              f"{100 * (cpu_med[mode + '-2'] / cpu_med['loop'] - 1):+.1f} % (2)")
    alone, both = statistics.median(cpu["loop"]), statistics.median(cpu["pool-2"])
    print(f"CPU time per point alone {1e3 * alone:.1f} ms, two at once (pool-2) {1e3 * both:.1f} ms "
          f"({100 * (both / alone - 1):+.1f} %): the cores slow each other down by that much, which bounds any "
          f"2-worker speed-up here by {2 * alone / both:.2f}x; pool-2 (plain threads, no Dask) reached "
          f"{med['loop'] / med['pool-2']:.2f}x")
    print(f"store (Zarr writes) overhead: {100 * (med['runner-loop'] / med['loop'] - 1):+.1f} %")
    print(f"other processes used up to {busy:.2f} cores (median per configuration) during the timings"
          + (": the machine was busy, so the speed-ups are not this machine's (rerun it on a quiet one)"
             if busy > BUSY_CORES else ": a quiet machine"))


if __name__ == "__main__":
    main()
