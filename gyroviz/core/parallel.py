"""Independent calls on threads: the compiled integrator releases the GIL, so full-model work
(sweeps in different directions or dampings, study points) runs on every core in one process."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Sequence


def run_threads(calls: Sequence[Callable[[], Any]], workers: int | None = None) -> list[Any]:
    """The results of `calls`, in order, computed on up to `workers` threads (default: the cores).

    The first exception a call raises is raised here (after the others have finished)."""
    n = min(len(calls), workers or os.cpu_count() or 1)
    if n <= 1:
        return [c() for c in calls]
    with ThreadPoolExecutor(max_workers=n, thread_name_prefix="gyroviz") as pool:
        futures = [pool.submit(c) for c in calls]
        return [f.result() for f in futures]
