"""The first run on a fresh machine against the next ones: numba compiling against loading its cache.

A fresh machine is simulated by pointing NUMBA_CACHE_DIR at an empty folder. Each round runs
`gyroviz simulate` (a short paper run) once cold, then once warm with the same folder, and
then the same through the Python API, which reports the preparation (`compile_s`) apart from
the integration (`elapsed_s`). Wall and CPU times (CPU: all threads of the child process).
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROUNDS = 3
_ROOT = str(Path(__file__).resolve().parent.parent)
CLI = ("-m", "gyroviz", "simulate", "--tau-end", "300")
API = ("-c", ("import json; from gyroviz import preset, simulate; s = simulate(preset('paper'), 300.0).stats; "
              "print(json.dumps([s.compile_s, s.elapsed_s]))"))


def _run(args: tuple[str, ...], cache: str) -> tuple[float, float, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache,
           "PYTHONPATH": os.pathsep.join(filter(None, (_ROOT, os.environ.get("PYTHONPATH"))))}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, *args], env=env, check=True, capture_output=True, text=True).stdout
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out


def main() -> None:
    rows: dict[str, list[tuple[float, float]]] = {"cold": [], "warm": []}
    prep: dict[str, list[tuple[float, float]]] = {"cold": [], "warm": []}
    for _ in range(ROUNDS):
        with tempfile.TemporaryDirectory(prefix="gyroviz-numba-") as cache:
            for kind in ("cold", "warm"):
                wall, cpu, _ = _run(CLI, cache)
                rows[kind].append((wall, cpu))
        with tempfile.TemporaryDirectory(prefix="gyroviz-numba-") as cache:
            for kind in ("cold", "warm"):
                prep[kind].append(tuple(json.loads(_run(API, cache)[2])))
    def med(xs, i):
        return statistics.median(x[i] for x in xs)
    for kind in ("cold", "warm"):
        print(f"gyroviz simulate, {kind} numba cache: wall {med(rows[kind], 0):6.2f} s  CPU {med(rows[kind], 1):6.2f} s"
              f"   API: compile_s {med(prep[kind], 0):6.3f} s  elapsed_s {med(prep[kind], 1):.4f} s"
              f"  (medians of {ROUNDS})")
    print(f"first run / next run: wall {med(rows['cold'], 0) / med(rows['warm'], 0):.1f}x, "
          f"CPU {med(rows['cold'], 1) / med(rows['warm'], 1):.1f}x")


if __name__ == "__main__":
    main()
