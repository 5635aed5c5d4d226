"""Running a study: batches of points on Dask (a local cluster or an existing scheduler), or
in a plain loop, with the results written to the store as each batch arrives."""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from gyroviz.core.parallel import DEFAULT_PROCESSES, close, connect  # noqa: F401  (the one local cluster)
from gyroviz.core.study import StudySpec, compute_batch, cost
from gyroviz.study.store import Store, fmt_duration

TASK_SECONDS = 2.0  # aimed length of one task: the per-task overhead (~ms) stays well below 1 %
TASKS_PER_THREAD = 4  # and enough tasks to balance the load at the end
TAIL_SHARE = 2  # a task holds at most 1/(TAIL_SHARE * threads) of the points left: single points last
FLUSH_SECONDS = 1.0  # results arriving within this are written together (a write costs ~10 ms)


@dataclass
class StudyResult:
    """What a run did: the store `path`, points `computed` now and `done` in all, seconds,
    the per-point `errors` and the Dask `dashboard` address (empty without one)."""

    path: Path
    computed: int
    done: int
    total: int
    elapsed_s: float
    workers: int
    errors: list[str] = field(default_factory=list)
    dashboard: str = ""


def batches(spec: StudySpec, pending: np.ndarray, points: int, threads: int = 1) -> list[np.ndarray]:
    """The pending points cut into tasks of at most `points`, shrinking towards the end.

    Each task takes at most 1 / (TAIL_SHARE * threads) of the points still left after it
    (guided self-scheduling), so the last tasks are single points and no thread waits long
    for another's last batch; Dask runs them in the order given. A study of steady states
    alone is cut into whole sigma lines (one vectorised branch computation each).
    """
    if len(pending) == 0:
        return []
    L = spec.line_length
    if set(spec.groups) == {"states"} and L > 1:
        lines = pending // L
        per_line = np.split(pending, np.flatnonzero(np.diff(lines)) + 1)
        k = max(1, round(points / L))
        return [np.concatenate(per_line[i:i + k]) for i in range(0, len(per_line), k)]
    out, i, n = [], 0, len(pending)
    while i < n:
        size = max(1, min(points, math.ceil((n - i) / (TAIL_SHARE * max(threads, 1)))))
        out.append(pending[i:i + size])
        i += size
    return out


def batch_points(spec: StudySpec, n_pending: int, threads: int) -> int:
    """Largest points per task: about TASK_SECONDS of work, and at least TASKS_PER_THREAD tasks per thread."""
    by_time = max(1, int(TASK_SECONDS / max(cost(spec), 1e-6)))
    by_balance = max(1, math.ceil(n_pending / (TASKS_PER_THREAD * max(threads, 1))))
    return max(1, min(by_time, by_balance))


class Progress:
    """Points done, rate and time left: one line rewritten in place on a terminal, else a line
    every `every` seconds (for a pipe or a log), also while a long batch is running."""

    def __init__(self, total: int, done: int, stream: TextIO | None = None, every: float = 5.0,
                 enabled: bool = True):
        self.total, self.done0, self.done = total, done, done
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every = 0.5 if self.tty else every
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.last = -math.inf
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._beat = None
        if enabled:
            self._beat = threading.Thread(target=self._heartbeat, name="study-progress", daemon=True)
            self._beat.start()

    def _heartbeat(self) -> None:
        while not self._stop.wait(self.every):
            self.update(self.done)

    def line(self) -> str:
        dt = time.perf_counter() - self.t0
        new = self.done - self.done0
        rate = new / dt if dt > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        return (f"study: {self.done}/{self.total} points ({100.0 * self.done / max(self.total, 1):.0f} %), "
                f"{rate:.3g} points/s, {fmt_duration(dt)} elapsed, "
                f"ETA {fmt_duration(left) if self.done < self.total else '0s'}")

    def update(self, done: int, force: bool = False) -> None:
        with self._lock:
            self.done = done
            now = time.perf_counter()
            if not self.enabled or (not force and now - self.last < 0.9 * self.every):
                return
            self.last = now
            self.stream.write(("\r" + self.line() + "\033[K") if self.tty else self.line() + "\n")
            self.stream.flush()

    def close(self) -> None:
        self._stop.set()
        if self._beat is not None:
            self._beat.join()
        if self.enabled:
            self.update(self.done, force=True)
            if self.tty:
                self.stream.write("\n")
                self.stream.flush()


def run_study(spec: StudySpec, out: str | Path, *, scheduler: str | None = None, workers: int | None = None,
              processes: bool | None = None, client=None, points_per_task: int | None = None,
              progress: bool = True, stream: TextIO | None = None,
              on_batch: Callable[[int, int], None] | None = None) -> StudyResult:
    """Compute every point of `spec` not yet in the store `out`, writing each batch as it comes.

    Parameters
    ----------
    spec : StudySpec
    out : path
        The Zarr store; if it holds the same study, only its missing points are computed.
    scheduler : str, optional
        Address of a running dask scheduler (tcp://host:port).
    workers : int, optional
        Local cluster size (default: the cores); 0 runs the points in a plain loop here.
    processes : bool, optional
        Local cluster of processes instead of threads.
    client : distributed.Client, optional
        An existing client (the caller keeps it open).
    points_per_task : int, optional
        Batch size (default: `batch_points`).
    progress : bool
        Progress lines on `stream` (default stderr).
    on_batch : callable, optional
        ``on_batch(done, total)`` after each batch is written.
    """
    from gyroviz import __version__

    t0 = time.perf_counter()
    store = Store.open(out, spec, version=__version__)
    pending = store.pending()
    total = spec.npoints
    errors: list[str] = []
    own = client is None and workers != 0
    dashboard = ""
    n_threads = 1
    if len(pending) == 0 or (workers == 0 and client is None and scheduler is None):
        own = False  # nothing to compute, or a plain loop: no cluster
    elif client is None:
        client = connect(scheduler, workers, processes)
    if client is not None:
        n_threads = max(1, sum(client.nthreads().values()))
        if _has_dashboard(client) and (scheduler or _bokeh()):
            dashboard = getattr(client, "dashboard_link", "") or ""
    bp = points_per_task or batch_points(spec, len(pending), n_threads)
    work = batches(spec, pending, bp, n_threads)
    bar = Progress(total, int(store.done.sum()), stream, enabled=progress)
    if dashboard and progress:
        bar.stream.write(f"study: Dask dashboard at {dashboard}\n")
    computed = 0
    sink = _Sink(store, errors, bar, on_batch)
    try:
        if client is None:
            for idx in work:
                computed += sink.take(compute_batch(spec, idx))
        else:
            from distributed import as_completed

            d = spec.to_dict()
            futures = [client.submit(compute_batch, d, idx, pure=False) for idx in work]
            for fut in as_completed(futures):
                computed += sink.take(fut.result())
                fut.release()
    finally:
        sink.flush()  # what has arrived is kept, also on Ctrl-C or a failed batch
        bar.close()
        if own and client is not None:
            close(client, scheduler)
    return StudyResult(store.path, computed, int(store.done.sum()), total, time.perf_counter() - t0,
                       n_threads, errors, dashboard)


class _Sink:
    """Takes batch results in and writes them at most every FLUSH_SECONDS (and at the end)."""

    def __init__(self, store: Store, errors: list, bar: Progress, on_batch):
        self.store, self.errors, self.bar, self.on_batch = store, errors, bar, on_batch
        self.last = time.perf_counter()

    def take(self, res) -> int:
        n = self.store.add(res)
        self.errors.extend(res.errors)
        now = time.perf_counter()
        # with a callback every batch is written before it is called (the caller may look)
        if self.on_batch is not None or now - self.last >= FLUSH_SECONDS:
            self.flush()
        return n

    def flush(self) -> None:
        if not self.store.held:
            return
        self.store.flush()
        self.last = time.perf_counter()
        done = int(self.store.done.sum())
        self.bar.update(done)
        if self.on_batch is not None:
            self.on_batch(done, self.store.spec.npoints)


def _has_dashboard(client) -> bool:
    try:
        return bool(client.scheduler_info().get("services", {}).get("dashboard"))
    except Exception:
        return False


def _bokeh() -> bool:
    from importlib.util import find_spec

    return find_spec("bokeh") is not None
