"""Study execution: full-model points per second on Dask, threads vs processes, 1 vs 2 workers.

The same points (paper-small-damping, sigma x c, the full cubic model from rest to a fixed
tau_end) are run by: a plain loop of `compute_batch` (the baseline), the study runner without
Dask (the loop plus the Zarr writes), and Dask local clusters of 1 and 2 threads (one process)
and 1 and 2 processes (one thread each). The clusters are started and warmed (compiled code
loaded in every worker) before the timings, which interleave the configurations in ABBA order
over several rounds; medians are reported. Goal: 2 workers >= 1.8x one, overhead of the
1-worker cluster against the plain loop <= 5 %. Cluster start-up is reported on its own.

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
from pathlib import Path

import numpy as np

import gyroviz
from gyroviz.core.study import Solver, StudySpec, compute_batch, parse_axis
from gyroviz.study.runner import run_study


def make_spec(points: int, tau_end: float) -> StudySpec:
    n_c = 2
    n_s = max(1, points // n_c)
    return StudySpec(gyroviz.preset("paper-small-damping"),
                     (parse_axis(f"sigma=-2e-4:2e-4:{n_s}"), parse_axis(f"c=2.5e-5:4e-5:{n_c}")),
                     ("transient",), Solver(tau_end=tau_end, run_on=0), preset="paper-small-damping")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=16)
    ap.add_argument("--tau-end", type=float, default=1e5)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)
    spec = make_spec(args.points, args.tau_end)
    n = spec.npoints
    idx = np.arange(n)
    compute_batch(spec, [0])  # compile / load the cache here
    # the share of a point's time spent in the compiled integrator, which runs without the GIL:
    # Amdahl's bound for k threads on k free cores, whatever else loads the machine now
    from gyroviz.core.study import run_length
    gil_free, whole = 0.0, 0.0
    for i in idx[: min(n, 4)]:
        p = spec.params_at(int(i))
        t0 = time.perf_counter()
        compute_batch(spec, [int(i)])
        whole += time.perf_counter() - t0
        gil_free += gyroviz.simulate(p, run_length(p, spec.solver), samples_per_period=8, progress=False).stats.elapsed_s
    f = min(gil_free / whole, 1.0)
    tmp = Path(tempfile.mkdtemp(prefix="bench_study-"))
    clients = {}
    startup = {}
    for name, procs, k in (("threads-1", False, 1), ("threads-2", False, 2), ("processes-1", True, 1),
                           ("processes-2", True, 2)):
        t0 = time.perf_counter()
        extra = {"host": "127.0.0.1"} if procs else {}
        cl = LocalCluster(n_workers=k if procs else 1, threads_per_worker=1 if procs else k, processes=procs,
                          dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR, **extra)
        c = Client(cl)
        c.run(lambda: compute_batch(spec.to_dict(), [0]) and None)  # warm every worker
        startup[name] = time.perf_counter() - t0
        clients[name] = c

    runs = 0

    def timed(name):
        nonlocal runs
        runs += 1
        out = tmp / f"r{runs}.zarr"
        t0 = time.perf_counter()
        if name == "loop":
            for i in idx:
                compute_batch(spec, [int(i)])
        elif name == "runner-loop":
            run_study(spec, out, workers=0, points_per_task=1, progress=False)
        else:
            run_study(spec, out, client=clients[name], progress=False)
        dt = time.perf_counter() - t0
        shutil.rmtree(out, ignore_errors=True)
        return dt

    names = ["loop", "runner-loop", "threads-1", "threads-2", "processes-1", "processes-2"]
    times: dict[str, list[float]] = {k: [] for k in names}
    for r in range(args.rounds):
        order = names if r % 2 == 0 else names[::-1]
        for name in order:
            times[name].append(timed(name))
    for c in clients.values():
        cl = c.cluster
        c.close()
        cl.close()
    shutil.rmtree(tmp, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"bench_study: {n} full-model points (cubic, tau_end {args.tau_end:g}, spp 8), {args.rounds} rounds, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    print(f"{'configuration':>14}  {'median s':>9}  {'points/s':>9}  {'vs loop':>8}  runs")
    for k in names:
        print(f"{k:>14}  {med[k]:9.3f}  {n / med[k]:9.3f}  {med['loop'] / med[k]:7.2f}x  "
              + " ".join(f"{t:.2f}" for t in times[k]))
    for mode in ("threads", "processes"):
        sp = med[f"{mode}-1"] / med[f"{mode}-2"]
        ov = med[f"{mode}-1"] / med["loop"] - 1
        print(f"{mode:>10}: speed-up 2 vs 1 worker {sp:.2f}x (goal >= 1.8x), overhead of 1 worker vs the loop "
              f"{100 * ov:+.1f} % (goal <= 5 %), start-up {startup[mode + '-1']:.2f} s / {startup[mode + '-2']:.2f} s")
    print(f"store (Zarr writes) overhead: {100 * (med['runner-loop'] / med['loop'] - 1):+.1f} %")
    print(f"GIL-free share of a point (time in the compiled integrator): {100 * f:.1f} %; Amdahl bound for "
          f"2 threads on 2 free cores: {1 / ((1 - f) + f / 2):.2f}x")


if __name__ == "__main__":
    main()
