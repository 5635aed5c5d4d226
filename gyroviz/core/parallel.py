"""Independent calls on every core: a Dask cluster (local, or one already running), or threads.

The compiled integrator releases the GIL, so full-model work (study points, sweeps in
different directions or dampings) runs on every core of one process; a Dask local cluster of
threads is the default, and a scheduler address runs the same work on a cluster of machines.
`gyroviz study`, `gyroviz sweep` and `gyroviz figures` all go through `connect` here.
dask.distributed is imported only when a cluster is used: without it (the optional ``study``
extra) `Calls` falls back to plain threads.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from importlib.util import find_spec
from typing import Any

from gyroviz.errors import ParameterError

# Default local cluster, chosen from benchmarks/bench_study.py: the compiled integrator
# releases the GIL, so one process with a thread per core serves full-model work as well as
# one process per core, and it starts in a fraction of the time.
DEFAULT_PROCESSES = False
CONNECT_TIMEOUT = 5.0


def run_threads(calls: Sequence[Callable[[], Any]], workers: int | None = None) -> list[Any]:
    """The results of `calls`, in order, computed on up to `workers` threads (default: the cores).

    The first exception a call raises is raised here (after the others have finished)."""
    n = min(len(calls), workers or os.cpu_count() or 1)
    if n <= 1:
        return [c() for c in calls]
    with ThreadPoolExecutor(max_workers=n, thread_name_prefix="gyroviz") as pool:
        futures = [pool.submit(c) for c in calls]
        return [f.result() for f in futures]


def has_dask() -> bool:
    """Whether dask.distributed is installed."""
    return find_spec("distributed") is not None


def connect(scheduler: str | None, workers: int | None = None, processes: bool | None = None):
    """A dask.distributed Client: on `scheduler`, or on a new local cluster of `workers`
    (default: the machine's cores) threads in one process, or processes."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError("--scheduler and the local Dask cluster need the 'study' extra "
                             "(pip install 'gyroviz[study]'); or use --workers 0 for a plain loop") from None
    if scheduler:
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ParameterError(f"--scheduler {scheduler!r} cannot be reached within {CONNECT_TIMEOUT:g} s "
                                 f"({reason}); give the address of a running dask scheduler, "
                                 "e.g. tcp://host:8786") from None
    n = workers or os.cpu_count() or 1
    processes = DEFAULT_PROCESSES if processes is None else processes
    logging.getLogger("distributed").setLevel(logging.ERROR)
    dashboard = "127.0.0.1:0"  # a free port (its pages need bokeh; without it none is shown)
    # threads: one in-process worker (inproc transport); processes: one per core on loopback
    extra = {"host": "127.0.0.1"} if processes else {}
    import dask

    # An idle local cluster's event loops take 2-3 % of a core, which the busy threads lose:
    # no statistical profiler in the workers (it samples every thread's stack every 10 ms under
    # the GIL, for a dashboard page few look at), the system monitor every 5 s rather than
    # 0.5 s, the event-loop tick every 200 ms rather than 20 ms (measured: 3.0 % -> 1.2 %)
    quiet = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.interval": "5s",
             "distributed.admin.tick.interval": "200ms"}
    with dask.config.set(quiet):
        cluster = LocalCluster(n_workers=n if processes else 1, threads_per_worker=1 if processes else n,
                               processes=processes, dashboard_address=dashboard, silence_logs=logging.ERROR,
                               **extra)
    return Client(cluster)


def close(client, scheduler: str | None = None) -> None:
    """Close a client from `connect`, and the local cluster it started (never a scheduler's)."""
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None and scheduler is None:
        cluster.close()


class Calls:
    """Runs lists of independent calls on one Dask client, started on first need.

    With `scheduler` the calls go to that cluster; otherwise to a local cluster of `workers`
    threads (default: the cores; `processes` for one process each), or, without
    dask.distributed installed, to plain threads. A single call, or `workers` = 0, runs here.
    Results come back in the order of the calls; a call's exception is raised.

    Use as a context manager, so a local cluster is closed at the end.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None, processes: bool | None = None):
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
            raise ParameterError(f"--workers {workers!r} is not allowed: 0 (here, one after another) or more")
        self.scheduler, self.workers, self.processes = scheduler, workers, processes
        self.client: Any = None

    def __enter__(self) -> Calls:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.client is not None:
            close(self.client, self.scheduler)
            self.client = None

    def run(self, calls: Sequence[Callable[[], Any]], size: int | None = None) -> list[Any]:
        """The results of `calls`, in order. `size`: the most calls that will ever run at once
        (a local cluster gets no more threads than that)."""
        calls = list(calls)
        if not calls:
            return []
        if self.scheduler is None and self.client is None:
            if self.workers == 0 or len(calls) == 1:
                return [c() for c in calls]
            if not has_dask():
                return run_threads(calls, self.workers)
        if self.client is None:
            cores = self.workers or os.cpu_count() or 1
            self.client = connect(self.scheduler, min(cores, max(size or len(calls), 1)), self.processes)
        futures = [self.client.submit(c, pure=False) for c in calls]
        try:
            return [f.result() for f in futures]
        finally:
            for f in futures:
                f.release()
