"""Parameter studies: the maps against the branches and single runs, resume, bad grids."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import gyroviz
from gyroviz.cli import main
from gyroviz.core.response import frequency_response
from gyroviz.core.study import (
    MODULATED,
    SETTLED,
    SETTLING,
    Solver,
    StudySpec,
    compute_batch,
    parse_axis,
    run_length,
)
from gyroviz.errors import ParameterError

xr = pytest.importorskip("xarray")
pytest.importorskip("zarr")

from gyroviz.study.maps import critical_damping, multivalued_intervals
from gyroviz.study.runner import run_study
from gyroviz.study.store import open_results

ROOT = Path(__file__).resolve().parents[1]
SMALL = gyroviz.preset("paper-small-damping")


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest.mark.slow
def test_uniqueness_map_agrees_with_the_branches(tmp_path):
    spec = StudySpec(SMALL, (parse_axis("sigma=-3e-4:3e-4:121"), parse_axis("c=1e-5:6e-5:51")), ("states",),
                     preset="paper-small-damping")
    run_study(spec, tmp_path / "u.zarr", workers=0, progress=False)
    ds = open_results(tmp_path / "u.zarr").load()
    assert ds["done"].all()
    ds_sigma = 6e-4 / 120
    dc = 1e-6
    # the multi-valued sigma intervals at c = 2.2e-5 against the folds of the branches
    row = ds.sel(c=2.2e-5, method="nearest")
    assert abs(float(row.c) - 2.2e-5) < 1e-12
    got = multivalued_intervals(ds.sigma.values, row["n_steady"].values)
    folds = np.sort(frequency_response(SMALL, np.linspace(-3e-4, 3e-4, 7), backbone=False).folds[:, 0])
    want = list(zip(folds[0::2], folds[1::2]))
    assert len(got) == len(want) == 2
    for (g0, g1), (w0, w1) in zip(got, want):
        assert 0 <= g0 - w0 < ds_sigma and 0 <= w1 - g1 < ds_sigma
    # the critical damping against a bisection on the root count of the polynomial route
    # (independent of the traced folds): on a sigma grid 50 times finer, and, since the
    # multi-valued interval shrinks to a point at the cusp, again 1e-9 apart around the
    # steepest rise of the single-valued response
    dense = np.linspace(-3e-4, 3e-4, 6001)

    def multi(c):
        q = SMALL.replace(c1=c, c2=c)
        br = frequency_response(q, dense, method="polynomial", backbone=False)
        _s, n = br.count()
        if n.max() > 1:
            return True
        steep = dense[np.argmax(np.abs(np.diff(br.a1)))]
        fine = np.linspace(steep - 2e-6, steep + 2e-6, 4001)
        return frequency_response(q, fine, method="polynomial", backbone=False).count()[1].max() > 1

    lo, hi = 2.2e-5, 6e-5
    assert multi(lo) and not multi(hi)
    while hi - lo > 1e-8:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if multi(mid) else (lo, mid)
    c_map = critical_damping(ds)
    assert c_map - dc <= hi <= c_map + 1e-12, (c_map, hi)
    # and each row's stable count is the branches' own count at that c
    k = 37
    br = frequency_response(SMALL.replace(c1=float(ds.c[k]), c2=float(ds.c[k])), ds.sigma.values, backbone=False)
    n = np.array([int((br.stable & (br.sigma == s)).sum()) for s in ds.sigma.values])
    np.testing.assert_array_equal(ds["n_stable"].isel(c=k).values, n)


def test_settling_map_equals_single_runs_bit_for_bit(tmp_path):
    solver = Solver(tau_end=1.5e5, run_on=0)
    spec = StudySpec(SMALL, (parse_axis("sigma=-1e-4:1e-4:3"), parse_axis("c=3e-5:5e-5:2")), ("transient",),
                     solver)
    res = run_study(spec, tmp_path / "s.zarr", workers=2, progress=False, points_per_task=1)
    assert res.computed == spec.npoints == 6
    ds = xr.open_zarr(tmp_path / "s.zarr").load()  # plain xarray: labelled, self-describing
    import json
    assert ds.attrs["gyroviz_version"] == gyroviz.__version__ and ds.sigma.attrs["scale"] == "linear"
    assert json.loads(ds.attrs["solver"]) == {**Solver().__dict__, "tau_end": 1.5e5, "run_on": 0}
    assert json.loads(ds.attrs["base_params"]) == SMALL.to_dict()
    assert ds["class"].attrs["flag_meanings"] == "settled settling modulated failed"
    for s, c in ((-1e-4, 3e-5), (1e-4, 5e-5), (0.0, 5e-5)):
        p = SMALL.replace(sigma=s, c1=c, c2=c)
        run = gyroviz.simulate(p, run_length(p, solver), model="cubic", samples_per_period=8, rtol=1e-10,
                               atol=1e-14, progress=False)
        ss = run.steady_state(200)
        pt = ds.sel(sigma=s, c=c)
        assert float(pt.a1) == ss.a1 and float(pt.a2) == ss.a2
        assert float(pt.peak_a1) == ss.peak_a1 and float(pt.peak_a2) == ss.peak_a2
        want = max(ss.settle_tau_phi, ss.settle_tau_theta)
        assert float(pt.settle_tau) == want or (np.isnan(want) and np.isnan(float(pt.settle_tau)))
        assert int(pt.nfev) == run.stats.nfev


def test_classes_follow_the_slow_flow():
    # sigma = -6e-5 at c = 2e-5: no stable steady state (past a Hopf point) -> modulated;
    # far off resonance the response settles
    p = SMALL.replace(c1=2e-5, c2=2e-5)
    br = frequency_response(p, [-6e-5, 2.5e-4], backbone=False)
    assert not br.stable[br.sigma == -6e-5].any() and br.stable[br.sigma == 2.5e-4].sum() == 1
    spec = StudySpec(p, (parse_axis("sigma=-6e-5:2.5e-4:2"),), ("transient",), Solver(tau_end=3e5, run_on=0))
    r = compute_batch(spec, [0, 1])
    assert r.point["class"][0] == MODULATED and r.point["attractor"][0] == -1
    # 3e5 is not enough for the off-resonance transient (decay 2/c = 1e5 per e-fold of the
    # beating): still settling; running on, it settles
    assert r.point["class"][1] == SETTLING and r.point["attractor"][1] == 0
    spec = StudySpec(p, (parse_axis("sigma=2.5e-4"),), ("transient",), Solver(tau_end=3e5, run_on=3))
    r = compute_batch(spec, [0])
    assert r.point["class"][0] == SETTLED and r.point["tau_run"][0] > 3e5 and r.point["attractor"][0] == 0


def test_basins_end_on_the_branches_stable_states():
    p = SMALL.replace(sigma=-1.2e-4)
    br = frequency_response(p, [-1.2e-4], backbone=False)
    a1_stable = np.sort(br.a1[br.stable])
    assert len(a1_stable) == 2
    spec = StudySpec(p, (parse_axis("phi0=-0.02:0:3"),), ("basin",))
    r = compute_batch(spec, np.arange(3))
    # from rest the low state; from phi0 = -0.02 (near the high state's phase) the high one
    np.testing.assert_array_equal(r.point["basin"], [1, 0, 0])
    np.testing.assert_allclose(r.point["basin_a1"], a1_stable[r.point["basin"]], rtol=1e-3)


def _done(path) -> int:
    try:
        import zarr
        return int(np.asarray(zarr.open_group(str(path), mode="r")["done"][...]).sum())
    except Exception:
        return 0


@pytest.mark.slow
def test_resume_after_a_kill(tmp_path):
    out = tmp_path / "r.zarr"
    args = [sys.executable, "-m", "gyroviz", "study", "--preset", "paper-small-damping",
            "--axis", "sigma=-2e-4:2e-4:12", "--quantities", "transient", "--tau-end", "2e5", "--run-on", "0",
            "--workers", "0", "--points-per-task", "1", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(args, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.time()
    while _done(out) < 3 and time.time() - t0 < 300:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = _done(out)
    assert 3 <= before < 12
    ds = open_results(out).load()
    assert np.isfinite(ds.a1.where(ds.done == 1, 0.0)).all()  # no hole marked done
    again = subprocess.run([*args[:-1], "--json"], env=_env(), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    import json
    summary = json.loads(again.stdout)
    assert summary["computed"] == 12 - before and summary["done"] == 12
    ds = open_results(out).load()
    spec = StudySpec.from_dict(json.loads(ds.attrs["study"]))
    ref = compute_batch(spec, np.arange(12))
    for k in ("a1", "a2", "settle_tau", "peak_a1"):
        np.testing.assert_array_equal(ds[k].values, ref.point[k])


@pytest.mark.parametrize("argv, message", [
    (["--axis", "sigma=1e-4:1e-4:5"], "empty: start equals stop"),
    (["--axis", "sigma=-1e-4:1e-4:0"], "0 points is an empty axis"),
    (["--axis", "foo=0:1:3"], "unknown study parameter 'foo'"),
    (["--axis", "c=-1e-5:1e-5:3"], "leaves the valid domain at c=-1e-05: c1=-1e-05 is not allowed"),
    (["--axis", "sigma=-2:0:3"], "leaves the valid domain at sigma=-2.0"),
    (["--axis", "c=0:1e-5:3:log"], "a logarithmic axis needs start > 0"),
    (["--axis", "sigma=a:b:3"], "axis sigma start='a' is not a number"),
    (["--axis", "sigma=0:1e-4:3", "--quantities", "states,bogus"], "'bogus' not allowed"),
])
def test_bad_grids_get_one_line(argv, message, capsys, tmp_path):
    code = main(["study", "--out", str(tmp_path / "x.zarr"), *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0] and "Traceback" not in err[0], err
    assert not (tmp_path / "x.zarr").exists()


def test_unreachable_scheduler_gets_one_line(capsys, tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = main(["study", "--axis", "sigma=0:1e-4:3", "--scheduler", f"tcp://127.0.0.1:{port}",
                 "--out", str(tmp_path / "x.zarr")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 2 and "cannot be reached" in err[-1], err  # the header line, the error


def test_a_different_study_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "x.zarr"
    assert main(["study", "--axis", "sigma=0:1e-4:3", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    code = main(["study", "--axis", "sigma=0:2e-4:3", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "holds a different study" in err[0]
    assert float(open_results(out).sigma.max()) == 1e-4


def test_spec_round_trip_and_axis_parsing():
    a = parse_axis("c=1e-5:5e-5:21:log")
    np.testing.assert_allclose(a.values, np.geomspace(1e-5, 5e-5, 21))
    spec = StudySpec(SMALL, (a, parse_axis("j4=0:0.1:3")), ("states", "basin"))
    assert StudySpec.from_dict(spec.to_dict()) == spec
    p = spec.params_at(spec.npoints - 1)
    assert p.c1 == p.c2 == 5e-5 and p.j4 == 0.1 and p.j3 == p.rigid_j3
    with pytest.raises(ParameterError, match="given twice"):
        StudySpec(SMALL, (a, a))


def test_progress_in_a_pipe_comes_every_few_seconds_also_within_a_batch():
    import io

    from gyroviz.study.runner import Progress

    buf = io.StringIO()
    bar = Progress(10, 0, buf, every=0.2)
    time.sleep(0.75)  # nothing finishes: the heartbeat still reports
    bar.update(4)
    bar.close()
    lines = buf.getvalue().splitlines()
    assert len(lines) >= 4 and lines[0].startswith("study: 0/10 points (0 %)")
    assert lines[-1].startswith("study: 4/10 points (40 %)") and "ETA" in lines[-1]


def test_sweep_classes_its_unsettled_steps():
    from gyroviz.core.sweep import sweep

    sigma = np.linspace(-3e-4, 3e-4, 21)
    sw = sweep(SMALL, sigma, "up", "slowflow")
    rec = sw.records()
    br = frequency_response(SMALL, sigma, backbone=False)
    assert any(not br.stable[br.sigma == s].any() for s in sigma)  # a sigma past the Hopf point
    for r in rec:
        n_stable = int((br.stable & (br.sigma == r["sigma"])).sum())
        if n_stable == 0:  # nothing to settle on: the motion must stay modulated
            assert r["class"] == "modulated" and not r["settled"], r
        if r["settled"]:
            assert r["class"] == "settled"
        assert r["a1_range"][0] <= r["a1"] <= r["a1_range"][1] * (1 + 1e-9) or not r["settled"]
    assert sum(r["class"] == "modulated" for r in rec) >= 1
    assert sum(r["class"] == "settled" for r in rec) >= 15


def test_critical_damping_and_intervals_on_a_made_up_map():
    sigma = np.linspace(-1, 1, 5)
    c = np.array([1.0, 2.0, 3.0, 4.0])
    n_steady = np.array([[3, 3, 1, 3, 1], [1, 3, 1, 1, 1], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1]])
    ds = xr.Dataset({"n_steady": (("c", "sigma"), n_steady),
                     "n_folds": (("c",), np.array([4, 2, 2, 0]))}, coords={"c": c, "sigma": sigma})
    assert multivalued_intervals(sigma, n_steady[0]) == [(-1.0, -0.5), (0.5, 0.5)]
    assert critical_damping(ds) == 4.0  # folds at c = 3 though no grid sigma caught them
    assert critical_damping(ds.drop_vars("n_folds")) == 3.0
    assert critical_damping(ds.assign(n_folds=("c", np.array([4, 2, 2, 2])))) is None


def test_per_period_envelope_against_the_direct_projection():
    from gyroviz.core.steady import harmonic_envelope

    p, n, m = 1.0 - 7.3e-5, 8, 500
    tau = np.arange(m * n + 1) * (2 * np.pi / p / n) + 1234.5   # simulate's grid, shifted
    # a constant first harmonic: the closed form
    a, Psi = 3.2e-3, 2.9
    phi = a * np.cos(p * tau - Psi) + 1e-4 * np.cos(3 * p * tau) + 2e-5
    rng = np.random.default_rng(7)
    theta = rng.standard_normal(len(tau))
    env = harmonic_envelope(tau, phi, theta, p, n)
    assert len(env.a1) == m
    np.testing.assert_allclose(env.a1, a, rtol=1e-11)
    np.testing.assert_allclose(np.angle(np.exp(1j * (env.Psi1 - Psi))), 0.0, atol=1e-10)
    # any signal: the mean of x e^{-i p tau} over each period, sample by sample
    blocks = theta[: m * n].reshape(m, n) * np.exp(-1j * p * tau[: m * n].reshape(m, n))
    A = blocks.mean(axis=1)
    np.testing.assert_allclose(env.a2, 2 * np.abs(A), rtol=1e-10)
    np.testing.assert_allclose(np.angle(np.exp(1j * (env.Psi2 + np.angle(A)))), 0.0, atol=1e-9)
    np.testing.assert_allclose(env.tau, tau[: m * n: n] + np.pi / p, rtol=1e-15)


def test_guided_batches_cover_every_point_once_and_end_small():
    from gyroviz.study.runner import batches

    spec = StudySpec(SMALL, (parse_axis("sigma=-1e-4:1e-4:50"), parse_axis("c=3e-5:5e-5:2")), ("transient",))
    pending = np.arange(3, 100)
    work = batches(spec, pending, 10, threads=2)
    np.testing.assert_array_equal(np.concatenate(work), pending)
    sizes = [len(w) for w in work]
    assert max(sizes) == 10 and sizes == sorted(sizes, reverse=True) and sizes[-4:] == [1, 1, 1, 1]
