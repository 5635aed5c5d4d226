"""Start-up of the light commands against a bare `python -c "import gyroviz"`.

Each round runs the baseline and every command once, in a fresh interpreter, in turn; the
figures are medians over the rounds of the per-round ratio command / baseline. Goal: at most
2x for `gyroviz --help` and `gyroviz presets`. Also lists which heavy packages each command
imported (none should be).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROUNDS = 21
GOAL = 2.0
HEAVY = ("numba", "llvmlite", "scipy", "trimesh", "rerun", "mcap", "matplotlib")
BASELINE = ("-c", "import gyroviz")
COMMANDS = {"gyroviz --help": ("-m", "gyroviz", "--help"), "gyroviz presets": ("-m", "gyroviz", "presets")}

_ROOT = str(Path(__file__).resolve().parent.parent)
_ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, (_ROOT, os.environ.get("PYTHONPATH"))))}


def _time(args: tuple[str, ...]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], env=_ENV, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _heavy_imports(cli_args: tuple[str, ...]) -> list[str]:
    probe = ("import sys, contextlib, io\nfrom gyroviz.cli import main\n"
             "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
             "    try:\n        main(sys.argv[1:])\n    except SystemExit:\n        pass\n"
             f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe, *cli_args], env=_ENV, check=True,
                         capture_output=True, text=True).stdout
    return out.split()


def main() -> None:
    for args in (BASELINE, *COMMANDS.values()):  # warm the OS caches and the device-parameter cache
        _time(args)
    base: list[float] = []
    times: dict[str, list[float]] = {name: [] for name in COMMANDS}
    ratios: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for i in range(ROUNDS):
        order = list(COMMANDS.items())
        if i % 2:
            order.reverse()
        b = _time(BASELINE)
        base.append(b)
        for name, args in order:
            t = _time(args)
            times[name].append(t)
            ratios[name].append(t / b)
    print(f"python -c 'import gyroviz': {statistics.median(base) * 1e3:.0f} ms (median of {ROUNDS})")
    met = True
    for name in COMMANDS:
        r = statistics.median(ratios[name])
        met &= r <= GOAL
        heavy = _heavy_imports(COMMANDS[name][2:])
        print(f"{name:<16} {statistics.median(times[name]) * 1e3:5.0f} ms  ratio {r:.2f} "
              f"(goal <= {GOAL}: {'met' if r <= GOAL else 'NOT met'})  heavy imports: {', '.join(heavy) or 'none'}")
    print(f"start-up goal (<= {GOAL}x import gyroviz): {'met' if met else 'NOT met'}")


if __name__ == "__main__":
    main()
