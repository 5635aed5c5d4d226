"""Run every benchmark: `python benchmarks/run.py [NAME ...]` (NAME: core, msm, viewer, recording, movie).

Each `bench_*.py` beside this file has a `main()` that prints medians and ratios against a
baseline measured in the same run, so a noisy shared machine still gives comparable figures.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path


def main(argv: list[str]) -> int:
    here = Path(__file__).parent
    files = sorted(here.glob("bench_*.py"))
    if argv:
        files = [f for f in files if f.stem.removeprefix("bench_") in argv]
        if not files:
            print(f"run.py: no benchmark named {', '.join(argv)}", file=sys.stderr)
            return 2
    for path in files:
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        print(f"=== {path.stem} ===", flush=True)
        t0 = time.perf_counter()
        sys.argv = [str(path)]  # each benchmark with its defaults, not run.py's names as its options
        module.main()
        print(f"({path.stem}: {time.perf_counter() - t0:.1f} s)\n", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
