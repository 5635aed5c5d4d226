"""The main job against a bare simulation of the same case.

Each round runs, in fresh interpreters and in alternating order, ``gyroviz simulate`` (the
baseline: the same preset, model, length and tolerances, no recording) and ``gyroviz run
--headless --save X.rrd`` (the default main job headless: MCAP and .rrd written, no viewer
started). The figure is the median over the rounds of the per-round ratio run / simulate.
Goal: at most 1.5x. Both commands run once before the rounds, so neither pays the first
run's compilation in a round: numba's (the integrator, and what the run's analysis
compiles), and Python's bytecode, which `compileall` writes first (Python writes it on a
first import anyway, unless PYTHONDONTWRITEBYTECODE is set, as on some CI machines: then
each start compiles every gyroviz module it imports, 0.14 s for those of `run`).

Usage: ``python benchmarks/bench_mainjob.py [ROUNDS] [-- extra options for both commands]``.
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROUNDS = 5
GOAL = 1.5
_ROOT = str(Path(__file__).resolve().parent.parent)
_ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, (_ROOT, os.environ.get("PYTHONPATH"))))}
_ENV.pop("DISPLAY", None)
_ENV.pop("WAYLAND_DISPLAY", None)


def _time(args: list[str], cwd: str) -> float:
    """Wall time of one command; its CPU time (user + system) is added to `CPU`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gyroviz", *args], env=_ENV, cwd=cwd, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU[args[0]].append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return wall


CPU: dict[str, list[float]] = {"simulate": [], "run": []}


def main() -> None:
    argv = sys.argv[1:]
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    rounds = int(argv[0]) if argv and argv[0] != "--" else ROUNDS
    with tempfile.TemporaryDirectory(prefix="gyroviz-bench-") as tmp:
        subprocess.run([sys.executable, "-m", "compileall", "-q", str(Path(_ROOT) / "gyroviz")], check=True,
                       stdout=subprocess.DEVNULL)
        warm = Path(tmp) / "warm"
        _time(["simulate", *extra], tmp)  # compile or load the integrator, warm the OS caches
        _time(["run", "--headless", "--save", str(warm / "x.rrd"), "--out", str(warm), *extra], tmp)
        shutil.rmtree(warm)
        sim, run, ratios = [], [], []
        for i in range(rounds):
            out = Path(tmp) / f"r{i}"
            jobs = [("simulate", ["simulate", *extra]),
                    ("run", ["run", "--headless", "--save", str(out / "x.rrd"), "--out", str(out), *extra])]
            if i % 2:
                jobs.reverse()
            times = {name: _time(args, tmp) for name, args in jobs}
            sim.append(times["simulate"])
            run.append(times["run"])
            ratios.append(times["run"] / times["simulate"])
            if not (out / "x.rrd").is_file() or not list(out.glob("*.mcap")):
                raise SystemExit(f"round {i}: the run did not write both x.rrd and its MCAP recording")
            for f in out.iterdir():  # keep the disk use of the rounds bounded
                f.unlink()
    cpu = [r / s for s, r in zip(CPU["simulate"][1:], CPU["run"][1:])]  # the first of each was the warm-up
    r = statistics.median(ratios)
    print(f"gyroviz simulate {' '.join(extra)}: {statistics.median(sim):.2f} s (median of {rounds})")
    print(f"gyroviz run --headless --save X.rrd: {statistics.median(run):.2f} s")
    print(f"ratio run / simulate: median {r:.2f} (pairs {', '.join(f'{x:.2f}' for x in ratios)}); "
          f"goal <= {GOAL}: {'met' if r <= GOAL else 'NOT met'}")
    print(f"CPU time (user + system, all threads) run / simulate: median {statistics.median(cpu):.2f} "
          f"(simulate {statistics.median(CPU['simulate'][1:]):.2f} s, run {statistics.median(CPU['run'][1:]):.2f} s): "
          "on a loaded machine the wall ratio tends to this one")


if __name__ == "__main__":
    main()
