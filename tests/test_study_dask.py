"""Studies on a real Dask cluster: a `dask scheduler` and two `dask worker` processes on 127.0.0.1."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("xarray")

import gyroviz
from gyroviz.core.study import Solver, StudySpec, compute_batch, parse_axis
from gyroviz.study.runner import run_study
from gyroviz.study.store import open_results

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")
pytestmark = [pytest.mark.slow, pytest.mark.skipif(not DASK.exists(), reason="the dask command is not installed")]
QUANTITIES = ("a1", "a2", "settle_tau", "peak_a1", "peak_a2", "class", "nfev")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-thread workers as subprocesses; yields (address, workers)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", "127.0.0.1:0"], env=env, cwd=tmp_path,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        workers = [subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                     "--host", "127.0.0.1", "--no-nanny", "--dashboard-address", "127.0.0.1:0",
                                     "--local-directory", str(tmp_path / f"w{i}")],
                                    env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                    start_new_session=True) for i in range(2)]
        procs += workers
        from distributed import Client

        t0 = time.time()
        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
        assert time.time() - t0 < 90
        yield address, workers
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _spec():
    p = gyroviz.preset("paper-small-damping")
    return StudySpec(p, (parse_axis("sigma=-2e-4:2e-4:5"), parse_axis("c=2.2e-5:4e-5:2")), ("transient",),
                     Solver(tau_end=5e4, run_on=0), preset="paper-small-damping")


def test_a_study_through_scheduler(cluster, tmp_path):
    address, _ = cluster
    out = tmp_path / "s.zarr"
    spec = _spec()
    args = [sys.executable, "-m", "gyroviz", "study", "--preset", "paper-small-damping",
            "--axis", "sigma=-2e-4:2e-4:5", "--axis", "c=2.2e-5:4e-5:2", "--quantities", "transient",
            "--tau-end", "5e4", "--run-on", "0", "--scheduler", address, "--out", str(out), "--json",
            "--points-per-task", "2"]
    r = subprocess.run(args, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["computed"] == summary["done"] == 10 and summary["threads"] == 2
    ds = open_results(out).load()
    ref = compute_batch(spec, np.arange(spec.npoints))  # the same points, here, in a plain loop
    assert json.loads(ds.attrs["study"]) == json.loads(json.dumps(spec.to_dict()))
    for k in QUANTITIES:
        np.testing.assert_array_equal(ds[k].values.ravel(), ref.point[k])


def test_a_worker_killed_mid_study(cluster, tmp_path):
    from distributed import Client

    address, workers = cluster
    spec = _spec()
    seen: list[int] = []

    def on_batch(done, total):
        seen.append(done)
        if len(seen) == 1:  # after the first batch: kill one worker outright
            os.killpg(workers[0].pid, signal.SIGKILL)

    with Client(address, timeout=30) as client:
        res = run_study(spec, tmp_path / "k.zarr", client=client, points_per_task=1, progress=False,
                        on_batch=on_batch)
    assert workers[0].poll() is not None  # it did die
    # every point reported exactly once: one write per batch, the counts strictly rising
    assert res.computed == res.done == spec.npoints == len(seen) and seen == list(range(1, 11))
    ds = open_results(tmp_path / "k.zarr").load()
    ref = compute_batch(spec, np.arange(spec.npoints))
    for k in QUANTITIES:
        np.testing.assert_array_equal(ds[k].values.ravel(), ref.point[k])


def test_a_sweep_through_scheduler(cluster):
    # both directions of a full-model sweep as tasks on the cluster: the same numbers as here
    from distributed import Client

    from gyroviz.core.sweep import sweep

    address, _ = cluster
    p = gyroviz.preset("paper-small-damping")
    args = [sys.executable, "-m", "gyroviz", "sweep", "--preset", "paper-small-damping", "--model", "cubic",
            "--sigma-min", "1e-4", "--sigma-max", "2e-4", "--points", "2", "--max-chunks", "2", "--run-on", "0",
            "--scheduler", address, "--json"]
    r = subprocess.run(args, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)["points"]
    want = [rec for d in ("up", "down")
            for rec in sweep(p, np.array([1e-4, 2e-4]), d, "cubic", max_chunks=2, run_on=0, rtol=1e-9).records()]
    assert [(q["direction"], q["sigma"], q["a1"], q["a2"], q["class"]) for q in got] == \
        [(q["direction"], q["sigma"], q["a1"], q["a2"], q["class"]) for q in want]
    with Client(address, timeout=30) as c:  # the scheduler did run them
        prefixes = c.run_on_scheduler(lambda dask_scheduler: list(dask_scheduler.task_prefixes))
    assert any("partial" in k or "sweep" in k for k in prefixes), prefixes
