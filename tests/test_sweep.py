"""Quasi-static sweeps: hysteresis on the slow flow and on the full equations."""

import math

import numpy as np
import pytest

from gyroviz import preset, simulate
from gyroviz.core.response import frequency_response
from gyroviz.core.steady import fit_harmonic
from gyroviz.core.sweep import sweep
from gyroviz.errors import ParameterError


def _which(b, s, a1, a2):
    """(index of the nearest predicted state at sigma s, its relative distance)."""
    sel = np.flatnonzero(b.sigma == s)
    d = np.hypot(b.a1[sel] - a1, b.a2[sel] - a2) / np.hypot(b.a1[sel], b.a2[sel])
    return sel[int(np.argmin(d))], float(d.min())


def test_slowflow_up_and_down_land_on_different_stable_branches():
    p = preset("paper-small-damping")
    sigma = np.linspace(-3e-4, 1e-4, 81)
    b = frequency_response(p, sigma, backbone=False)
    lo, hi = b.multivalued()
    up, down = sweep(p, sigma, "up"), sweep(p, sigma, "down")
    assert np.all(np.diff(up.sigma) > 0) and np.all(np.diff(down.sigma) < 0)
    differ = 0
    for s in sigma[(sigma > lo) & (sigma < hi)]:
        iu = np.flatnonzero(up.sigma == s)[0]
        idn = np.flatnonzero(down.sigma == s)[0]
        if not (up.settled[iu] and down.settled[idn]):
            continue  # past a Hopf point the motion is modulated: no steady state to land on
        ku, du = _which(b, s, up.a1[iu], up.a2[iu])
        kd, dd = _which(b, s, down.a1[idn], down.a2[idn])
        assert b.stable[ku] and b.stable[kd] and du < 1e-3 and dd < 1e-3
        differ += ku != kd
    assert differ >= 5
    # outside the multi-valued range both sweeps agree
    out = (sigma < lo) | (sigma > hi)
    assert np.allclose(up.a1[out], down.a1[::-1][out], rtol=2e-3)


@pytest.mark.slow
def test_cubic_sweeps_show_hysteresis():
    p = preset("paper-small-damping")
    sigma = np.array([-1.25e-4, -1.15e-4])
    b = frequency_response(p, sigma, backbone=False)
    up = sweep(p, sigma, "up", "cubic", rtol=1e-8, tol=2e-3)
    # the down-sweep starts on the upper branch (as if it had come down from above)
    i = int(np.argmax(np.where(b.sigma == sigma[1], b.a1, -1)))
    start = dict(phi0=b.a1[i] * math.cos(b.Psi1[i]), dphi0=(1 + sigma[1]) * b.a1[i] * math.sin(b.Psi1[i]),
                 theta0=b.a2[i] * math.cos(b.Psi2[i]), dtheta0=(1 + sigma[1]) * b.a2[i] * math.sin(b.Psi2[i]))
    down = sweep(p.replace(**start), sigma, "down", "cubic", rtol=1e-8, tol=2e-3)
    for s in sigma:
        ku, du = _which(b, s, up.a1[up.sigma == s][0], up.a2[up.sigma == s][0])
        kd, dd = _which(b, s, down.a1[down.sigma == s][0], down.a2[down.sigma == s][0])
        assert ku != kd and b.stable[ku] and b.stable[kd] and du < 1e-2 and dd < 1e-2
        assert b.a1[kd] > 5 * b.a1[ku]


def test_full_model_steps_carry_the_state_with_a_continuous_drive():
    # two sweep steps at one sigma must equal one run twice as long
    p = preset("paper").replace(sigma=3e-5)
    n = 2000
    sw = sweep(p, [p.sigma, p.sigma], "up", "cubic", chunk_tau=n * p.drive_period, max_chunks=1, run_on=0,
               rtol=1e-10, samples_per_period=16)
    run = simulate(p, 2 * n * p.drive_period, rtol=1e-10, samples_per_period=16)
    sel = slice(len(run.tau) - 200 * 16, None)   # whole periods, as the sweep fits
    a1, P1 = fit_harmonic(run.tau[sel], run.phi[sel], p.p)
    assert sw.a1[1] == pytest.approx(a1, rel=1e-7)
    assert abs(sw.Psi1[1] - P1) < 1e-6


def test_bad_arguments():
    with pytest.raises(ParameterError, match="direction='sideways' is not allowed; allowed: up, down"):
        sweep(preset("paper"), [0.0], "sideways")
    with pytest.raises(ParameterError, match="model='rk4' is not allowed"):
        sweep(preset("paper"), [0.0], model="rk4")
    with pytest.raises(ParameterError, match=r"sigma=\[\] is not allowed"):
        sweep(preset("paper"), [])


@pytest.mark.parametrize("points", [25, 41])
def test_every_stable_branch_is_swept_whatever_the_grid(points):
    """Fig. 5's sweeps: from rest the down-sweep meets the large-amplitude branch or not by the
    grid step; sweeping also from a state on every branch left unvisited shows it either way,
    and its jump at the fold where the polynomial steady states say it ends."""
    from gyroviz.core.sweep import on_state, unvisited

    p = preset("paper-small-damping")
    b = frequency_response(p, np.linspace(-2.5e-4, 1.5e-4, 801))
    grid = np.linspace(-2.0e-4, 0.8e-4, points)
    runs = [sweep(p, grid, d) for d in ("up", "down")]
    for start in unvisited(b, runs):
        s0 = start[0]
        runs.append(sweep(on_state(p, *start), np.concatenate([[s0], grid[grid < s0]]), "down"))
    top = max(runs, key=lambda sw: sw.a1.max())
    fold = b.folds[np.argmax(b.folds[:, 1])]                  # the large branch's fold (sigma, a1, a2)
    assert top.a1.max() > 0.8 * fold[1]
    # on the branch down to the fold, off it past the fold
    assert np.all(top.a1[top.sigma > fold[0]][-2:] > 0.7 * fold[1]) or top.sigma.min() > fold[0]
    below = top.sigma < fold[0]
    assert below.any() and top.a1[below].max() < 0.4 * fold[1]


def test_on_state_starts_the_full_model_on_the_steady_state():
    from gyroviz.core.sweep import on_state

    p = preset("paper-large-damping")
    b = frequency_response(p, [-3e-5])
    start = on_state(p, -3e-5, b.a1[0], b.Psi1[0], b.a2[0], b.Psi2[0])
    run = simulate(start, 2 * math.pi / start.p * 400)
    ss = run.steady_state(periods=200)
    assert ss.a1 == pytest.approx(b.a1[0], rel=2e-3) and ss.a2 == pytest.approx(b.a2[0], rel=2e-3)
    assert run.envelope().a1[0] == pytest.approx(b.a1[0], rel=2e-3)   # no transient from rest


@pytest.mark.slow
def test_a_slow_transient_runs_on_and_a_modulation_does_not():
    # sigma = -6e-5 (between the Hopf points, no stable state): modulated whatever the run-on;
    # the next two steps start from that modulated motion and creep to their one stable state
    # slower than the chunk cap allows: still settling when cut, settled on the branch when run on
    p = preset("paper-small-damping")
    sigma = np.array([-6e-5, -4.5e-5, -3e-5])
    b = frequency_response(p, sigma, backbone=False)
    assert not b.stable[b.sigma == sigma[0]].any()
    assert all(b.stable[b.sigma == s].sum() == 1 for s in sigma[1:])
    cut = sweep(p, sigma, "up", "cubic", run_on=0)
    assert [r["class"] for r in cut.records()] == ["modulated", "settling", "settling"]
    on = sweep(p, sigma, "up", "cubic", run_on=3)
    rec = on.records()
    assert [r["class"] for r in rec] == ["modulated", "settled", "settled"]
    assert on.settled.tolist() == [False, True, True] and np.all(on.tau[1:] > cut.tau[1:])
    # the first step is the same motion in both (a modulation is not run on)
    assert on.a1[0] == cut.a1[0] and on.tau[0] == cut.tau[0]
    # run on, the steps end on the branches' stable state (the slow flow, an independent model)
    for r in rec[1:]:
        k, d = _which(b, r["sigma"], r["a1"], r["a2"])
        assert b.stable[k] and d < 2e-3, (r, d)
    # the modulated step's amplitude range over the last chunk is wide, the settled ones' narrow
    assert rec[0]["a1_range"][1] - rec[0]["a1_range"][0] > 0.1 * rec[0]["a1"]
    assert all(r["a1_range"][1] - r["a1_range"][0] < 2e-3 * r["a1"] for r in rec[1:])


def test_sweep_json_and_csv_carry_the_class_and_the_ranges(tmp_path, capsys):
    import csv
    import json

    from gyroviz.cli import main

    csv_path = tmp_path / "s.csv"
    assert main(["sweep", "--preset", "paper-small-damping", "--points", "11", "--direction", "up", "--json",
                 "--csv", str(csv_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    pts = out["points"]
    b = frequency_response(preset("paper-small-damping"), np.array([q["sigma"] for q in pts]), backbone=False)
    for q in pts:
        assert q["class"] in ("settled", "settling", "modulated")
        assert q["a1_range"][0] <= q["a1"] * (1 + 1e-9) and q["a1"] <= q["a1_range"][1] * (1 + 1e-9)
        if not b.stable[b.sigma == q["sigma"]].any():  # nothing stable to settle on
            assert q["class"] == "modulated"
    assert any(q["class"] == "modulated" for q in pts)
    rows = list(csv.DictReader(csv_path.open()))
    assert [r["class"] for r in rows] == [q["class"] for q in pts]
    assert [float(r["a1_max"]) for r in rows] == [q["a1_range"][1] for q in pts]


@pytest.mark.parametrize("argv, message", [
    (["--run-on", "-1"], "--run-on -1 is not allowed"),
    (["--workers", "-2", "--model", "cubic"], "--workers -2 is not allowed"),
])
def test_bad_sweep_options_get_one_line(argv, message, capsys):
    from gyroviz.cli import main

    code = main(["sweep", "--points", "3", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err


@pytest.mark.slow
def test_the_default_cubic_sweep_tells_modulation_from_slow_transients():
    # `gyroviz sweep --preset paper-small-damping --model cubic` (41 sigma, both ways): each class
    # against the slow flow's branches at the state the full model reached: modulated exactly
    # where the nearest steady state is unstable (past a Hopf point) or there is none nearby;
    # every other step settles on a stable state, the slow ones after running on past the cap
    from gyroviz.core.parallel import run_threads

    p = preset("paper-small-damping")
    sigma = np.linspace(-3e-4, 3e-4, 41)
    b = frequency_response(p, sigma, backbone=False)
    sweeps = run_threads([lambda d=d: sweep(p, sigma, d, "cubic", progress=False) for d in ("up", "down")])
    cap = 20 * (1 / 2.2e-5)
    classes, ran_on = [], 0
    for sw in sweeps:
        for r in sw.records():
            k, d = _which(b, r["sigma"], r["a1"], r["a2"])
            classes.append(r["class"])
            if r["class"] == "modulated":
                assert not (b.stable[k] and d < 1e-2), (r, d)
                assert r["a1_range"][1] - r["a1_range"][0] > 0.02 * r["a1"]
            else:
                assert r["class"] == "settled" and b.stable[k] and d < 2e-3, (r, d)
                ran_on += r["tau"] > cap * 1.01
    assert classes.count("modulated") == 3 and ran_on == 8


def test_a_slow_flow_step_cut_at_the_cap_integrates_its_last_chunk_once(monkeypatch):
    # sigma = -6e-5 has no stable state: the step is modulated and stops at the first cap; the
    # amplitude range it reports is that of the slow flow over its last chunk, integrated once
    import gyroviz.core.sweep as sweep_mod
    from gyroviz.core import modulation as mod
    from gyroviz.core.slowflow import integrate_states, settle

    calls = []
    monkeypatch.setattr(sweep_mod, "integrate_states", lambda q, x0, t: calls.append(x0) or integrate_states(q, x0, t))
    p = preset("paper-small-damping")
    T = 4 / min(p.c1, p.c2)
    sw = sweep(p, [-6e-5], "up", chunk_tau=T, max_chunks=3, run_on=0, progress=False)
    assert sw.records()[0]["class"] == "modulated" and sw.tau[0] == 3 * T and len(calls) == 1
    # the same three chunks by hand, from the sweep's own start
    q = mod.coefficients(p, -6e-5)
    A1, A2 = mod.initial_amplitudes(p.replace(sigma=-6e-5))
    x = np.array([A1.real, A1.imag, A2.real, A2.imag])
    for _ in range(2):
        x = settle(q, x, T)
    np.testing.assert_array_equal(calls[0], x)
    xs, _ = integrate_states(q, x, np.linspace(0.0, T, 101))
    a1s, a2s = mod.polar(xs)[:2]
    assert sw.a1_range[0].tolist() == [a1s.min(), a1s.max()] and sw.a2_range[0].tolist() == [a2s.min(), a2s.max()]
    assert sw.a1[0] == pytest.approx(mod.polar(settle(q, x, T))[0], rel=1e-12)
