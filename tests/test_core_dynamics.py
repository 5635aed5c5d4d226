"""The equations of motion and the integrator against independent references."""

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gyroviz import Params, SimulationError, simulate
from gyroviz.core.equations import rhs_python

FREE = dict(c1=0.0, c2=0.0, f0=0.0)
# A general rigid-body inertia set (j4 != 0, j3 != 1): every coupling term of the models is active.
GENERAL_J = dict(j1=0.3, j2=-0.8, j3=0.8, j4=0.4)


def test_linear_undamped_limit_matches_the_exact_solution():
    p = Params(omega_z=0.0, alpha1=0.0, alpha2=0.0, w=1.3, phi0=0.01, dphi0=-0.02, theta0=0.005,
               dtheta0=0.004, **FREE)
    for model in ("cubic", "exact"):
        run = simulate(p, 200.0, model=model)
        tau = run.tau
        phi = p.phi0 * np.cos(tau) + p.dphi0 * np.sin(tau)
        theta = p.theta0 * np.cos(p.w * tau) + p.dtheta0 / p.w * np.sin(p.w * tau)
        assert np.max(np.abs(run.phi - phi)) < 1e-10, model
        assert np.max(np.abs(run.theta - theta)) < 1e-10, model
        assert np.max(np.abs(run.dphi - (-p.phi0 * np.sin(tau) + p.dphi0 * np.cos(tau)))) < 1e-10


def test_linear_gyroscopic_modes_split_by_omega_z():
    """phi + i theta obeys z'' + i wz z' + z = 0 (Sec. 5 inertias, linear): two exact modes."""
    wz = 0.05
    p = Params(omega_z=wz, alpha1=0.0, alpha2=0.0, j1=0.0, phi0=0.01, **FREE)
    run = simulate(p, 300.0, model="cubic")
    lam = 1j * (-wz + np.array([1, -1]) * math.sqrt(wz**2 + 4)) / 2
    # z(0) = phi0, z'(0) = 0  ->  coefficients of the two exponentials
    c = np.linalg.solve(np.array([[1, 1], lam]), np.array([p.phi0, 0.0]))
    z = c[0] * np.exp(lam[0] * run.tau) + c[1] * np.exp(lam[1] * run.tau)
    assert np.max(np.abs(run.phi - z.real)) < 1e-10
    assert np.max(np.abs(run.theta - z.imag)) < 1e-10


def test_linear_forced_damped_steady_state_matches_the_complex_amplitudes():
    p = Params(omega_z=0.02, alpha1=0.0, alpha2=0.0, j1=0.0, c1=0.05, c2=0.04, f0=1e-3, sigma=0.01, w=1.0)
    run = simulate(p, 1500.0, rtol=1e-11)  # transients decay as exp(-0.02 tau)
    ss = run.steady_state(periods=20)
    P = p.p
    M = np.array([[1 - P**2 + 1j * P * p.c1, 1j * P * p.j2 * p.omega_z],
                  [1j * P * p.j3 * p.omega_z, p.w**2 - P**2 + 1j * P * p.c2]])
    Phi, Theta = np.linalg.solve(M, np.array([-1j * p.f0, 0.0]))
    assert ss.a1 == pytest.approx(abs(Phi), rel=1e-6)
    assert ss.a2 == pytest.approx(abs(Theta), rel=1e-6)
    assert math.remainder(ss.Psi1 + np.angle(Phi), 2 * math.pi) == pytest.approx(0, abs=1e-6)
    assert math.remainder(ss.Psi2 + np.angle(Theta), 2 * math.pi) == pytest.approx(0, abs=1e-6)


@pytest.mark.parametrize("model", ["cubic", "exact"])
@pytest.mark.parametrize("omega_z", [0.0, 0.03])
def test_energy_or_jacobi_integral_is_conserved_over_1e4_periods(model, omega_z):
    # Large angles, so the nonlinear and gyroscopic terms all matter.
    p = Params(omega_z=omega_z, alpha1=1.0, alpha2=0.8, w=1.1, phi0=0.3, theta0=-0.2, dtheta0=0.1,
               **GENERAL_J, **FREE)
    run = simulate(p, 2 * math.pi * 1e4, model=model, samples_per_period=8)
    e = run.energy
    conserved = e.jacobi if omega_z else e.total
    if omega_z == 0.0:
        assert np.array_equal(e.jacobi, e.total)
    scale = np.max(np.abs(e.kin_drive)) + np.max(np.abs(e.kin_sense))
    drift = np.max(np.abs(conserved - conserved[0])) / scale
    assert drift < 1e-7
    # the modes really exchange energy, so conservation is not trivial
    assert np.ptp(e.kin_sense + e.pot_sense) > 1e-3 * scale


def test_jacobi_integral_is_not_the_mode_energy_sum_when_the_substrate_turns():
    p = Params(omega_z=0.03, phi0=0.3, theta0=-0.2, **GENERAL_J, **FREE)
    e = simulate(p, 2 * math.pi * 200, model="exact").energy
    drift = lambda x: np.ptp(x) / np.max(np.abs(x))  # noqa: E731
    assert drift(e.total) > 100 * drift(e.jacobi)


def _max_difference_exact_vs_cubic(eps):
    p = Params(omega_z=0.0, phi0=eps, theta0=0.8 * eps, dtheta0=0.3 * eps, **GENERAL_J, **FREE)
    a, b = (simulate(p, 2 * math.pi * 20, model=m, rtol=1e-13, atol=1e-18) for m in ("exact", "cubic"))
    return max(np.max(np.abs(a.phi - b.phi)), np.max(np.abs(a.theta - b.theta)))


def test_exact_and_cubic_differ_at_fifth_order():
    """With omega_z = 0 the models differ only by terms of degree 5 (sin, cos expansions)."""
    d_small, d1, d2 = (_max_difference_exact_vs_cubic(e) for e in (1e-3, 0.02, 0.04))
    assert d_small < 1e-12  # agree at small amplitude
    assert d2 > 1e-7  # differ measurably at large amplitude
    assert 2**5 * 0.75 < d2 / d1 < 2**5 * 1.25


def test_compiled_integrator_matches_scipy_dop853():
    p = Params(omega_z=0.01, phi0=0.1, theta0=0.05, c1=1e-3, c2=2e-3, f0=1e-3, **GENERAL_J)
    tau_end = 2 * math.pi * 30
    for model in ("cubic", "exact"):
        run = simulate(p, tau_end, model=model, rtol=1e-9, atol=1e-12)
        ref = solve_ivp(rhs_python(model, p), (0, run.tau[-1]), p.y0, method="DOP853",
                        t_eval=run.tau, rtol=1e-9, atol=1e-12)
        y = np.vstack([run.phi, run.dphi, run.theta, run.dtheta])
        assert np.max(np.abs(y - ref.y)) < 1e-11, model
        # the same algorithm: the same work, to within the different end-of-run handling
        assert abs(run.stats.nfev - ref.nfev) <= 0.05 * ref.nfev


def test_escape_over_the_barrier_is_reported_with_tau_and_angle():
    p = Params(f0=0.3, c1=0.0)
    with pytest.raises(SimulationError, match=r"escaped over the softening barrier at tau=[\d.]+: phi=-?[\d.]+ rad"):
        simulate(p, 1000.0, model="exact")
    with pytest.raises(SimulationError, match="theta="):
        simulate(Params(f0=0.0, theta0=1.2, alpha2=1.0), 100.0)


def test_samples_are_on_the_drive_period_grid():
    p = Params(sigma=0.01)
    run = simulate(p, 100.0, samples_per_period=16)
    dtau = 2 * math.pi / p.p / 16
    assert np.allclose(np.diff(run.tau), dtau, rtol=0, atol=1e-12)
    assert run.tau[-1] <= 100.0 < run.tau[-1] + dtau
    assert np.allclose(run.t, run.tau / p.omega1)


def test_callback_runs_beside_the_integration_in_order_and_sees_the_final_samples():
    """The callback runs on a helper thread, gets contiguous blocks in order, and every
    block it is handed already holds the samples the returned Run has."""
    import threading

    params = Params(omega_z=0.0)
    seen, threads, copies = [], set(), []

    def cb(start, stop, tau, y):
        seen.append((start, stop))
        threads.add(threading.current_thread())
        copies.append(y[:, start:stop].copy())

    run = simulate(params, 2e4, callback=cb)
    assert threading.main_thread() not in threads and len(threads) == 1
    assert seen[0][0] == 0 and seen[-1][1] == len(run)
    assert all(a[1] == b[0] for a, b in itertools.pairwise(seen)) and len(seen) > 2
    np.testing.assert_array_equal(np.concatenate(copies, axis=1), np.stack([run.phi, run.dphi, run.theta, run.dtheta]))


def test_a_callback_error_stops_the_callbacks_and_is_raised_by_simulate():
    calls = []

    class Stop(Exception):
        pass

    def cb(start, stop, tau, y):
        calls.append(stop)
        if len(calls) == 2:
            raise Stop(f"at {stop}")

    with pytest.raises(Stop, match=r"at \d+"):
        simulate(Params(omega_z=0.0), 1e5, callback=cb)
    assert len(calls) == 2  # none after the failing one


def test_ctrl_c_during_a_run_waits_for_the_callback_under_way():
    """A recorder closes its file once simulate has raised: by then no callback may still run,
    even when Ctrl-C comes again while simulate waits for it."""
    import signal
    import threading
    import time

    main = threading.main_thread().ident
    state = {"calls": 0, "running": False}

    def cb(start, stop, tau, y):
        state["calls"] += 1
        state["running"] = True
        if state["calls"] == 2:  # Ctrl-C twice while this call is still busy
            for _ in range(2):
                signal.pthread_kill(main, signal.SIGINT)
                time.sleep(0.2)
        state["running"] = False

    with pytest.raises(KeyboardInterrupt):
        simulate(Params(omega_z=0.0), 1e5, callback=cb)
    assert state["calls"] >= 2 and not state["running"]


def test_the_dop853_tableau_is_scipys_value_for_value():
    from scipy.integrate._ivp import dop853_coefficients as theirs

    from gyroviz.core import dop853_coefficients as ours

    for name in ("A", "B", "C", "E3", "E5", "D"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name), err_msg=name)
    assert (ours.N_STAGES, ours.N_STAGES_EXTENDED, ours.INTERPOLATOR_POWER) == \
        (theirs.N_STAGES, theirs.N_STAGES_EXTENDED, theirs.INTERPOLATOR_POWER)


def test_a_third_ctrl_c_gives_up_waiting_for_a_hanging_callback():
    import signal
    import threading
    import time

    main = threading.main_thread().ident
    release = threading.Event()
    state = {"calls": 0}

    def cb(start, stop, tau, y):
        state["calls"] += 1
        if state["calls"] == 2:
            for _ in range(3):
                signal.pthread_kill(main, signal.SIGINT)
                time.sleep(0.2)
            release.wait(10)  # hangs until the test lets it go

    with pytest.raises(KeyboardInterrupt) as err:
        simulate(Params(omega_z=0.0), 1e5, callback=cb)
    assert not release.is_set() and any("gave up waiting" in n for n in getattr(err.value, "__notes__", []))
    release.set()


def _generic_dop853(model, p, n, dtau, rtol, atol):
    """The DOP853 loop over scipy's full tableau, zero coefficients included, in plain Python:
    the form the unrolled stages of `gyroviz.core.dop853` must reproduce bit for bit."""
    from scipy.integrate._ivp import dop853_coefficients as tab

    from gyroviz.core.equations import MODELS, rhs

    code, q = MODELS[model], p.as_array()
    f = lambda t, y: (rhs(code, t, y, q, out := np.empty(4)), out)[1]  # noqa: E731
    t, y, t_end, k, res = 0.0, p.y0, (n - 1) * dtau, 0, np.empty((4, n))
    fy = f(t, y)
    sc = atol + np.abs(y) * rtol  # Hairer's first step
    d0, d1 = (math.sqrt(sum((v[i] / sc[i]) ** 2 for i in range(4)) / 4) for v in (y, fy))
    h0 = min(1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1, t_end)
    d2 = math.sqrt(sum(((f(h0, y + h0 * fy) - fy)[i] / sc[i]) ** 2 for i in range(4)) / 4) / h0
    h1 = max(1e-6, h0 * 1e-3) if d1 <= 1e-15 and d2 <= 1e-15 else (0.01 / max(d1, d2)) ** (1 / 8)
    h_abs = min(100.0 * h0, h1, t_end)

    def combine(a, K, s, base, h):
        acc = np.zeros(4)
        for j in range(s):
            acc = acc + a[j] * K[j]
        return base + h * acc

    while k < n:
        rejected = False
        while True:
            t_new = min(t + h_abs, t_end)
            h = t_new - t
            h_abs = abs(h)
            K = np.zeros((16, 4))
            K[0] = fy
            for s in range(1, 12):
                K[s] = f(t + tab.C[s] * h, combine(tab.A[s], K, s, y, h))
            y_new = combine(tab.B, K, 12, y, h)
            K[12] = f(t + h, y_new)
            err5, err3 = combine(tab.E5, K, 13, 0.0, 1.0), combine(tab.E3, K, 13, 0.0, 1.0)
            sc = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
            e5, e3 = sum((err5[i] / sc[i]) ** 2 for i in range(4)), sum((err3[i] / sc[i]) ** 2 for i in range(4))
            err = 0.0 if e5 == 0.0 and e3 == 0.0 else h_abs * e5 / math.sqrt((e5 + 0.01 * e3) * 4)
            if err < 1.0:
                factor = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** (-1 / 8))
                h_abs *= min(1.0, factor) if rejected else factor
                break
            h_abs *= max(0.2, 0.9 * err ** (-1 / 8))
            rejected = True
        if k * dtau <= t_new:
            for s in range(13, 16):
                K[s] = f(t + tab.C[s] * h, combine(tab.A[s], K, s, y, h))
            dy = y_new - y
            F = [dy, h * K[0] - dy, 2.0 * dy - h * (K[12] + K[0])]
            F += [combine(tab.D[r], K, 16, 0.0, h) for r in range(4)]
            while k < n and k * dtau <= t_new:
                x = (k * dtau - t) / h
                v = np.zeros(4)
                for r in range(6, -1, -1):
                    v = (v + F[r]) * (x if (6 - r) % 2 == 0 else 1.0 - x)
                res[:, k] = y + v
                k += 1
        t, y, fy = t_new, y_new, K[12]
    return res


@pytest.mark.parametrize("model", ["cubic", "exact"])
def test_the_unrolled_stages_give_the_generic_tableau_loop_bit_for_bit(model):
    p = Params(omega_z=0.01, phi0=0.1, theta0=0.05, c1=1e-3, c2=2e-3, f0=1e-3, **GENERAL_J)
    run = simulate(p, 2 * math.pi * 4, model=model, rtol=1e-9, atol=1e-12)
    ref = _generic_dop853(model, p, len(run), run.tau[1], 1e-9, 1e-12)
    np.testing.assert_array_equal(np.vstack([run.phi, run.dphi, run.theta, run.dtheta]), ref)


def test_the_unrolled_stages_are_those_the_generator_writes_from_the_tableau():
    from pathlib import Path

    from gyroviz.core import dop853, dop853_codegen

    text = Path(dop853.__file__).read_text()
    assert dop853_codegen.source() in text, "run python -m gyroviz.core.dop853_codegen"


def test_elapsed_s_excludes_compiling_and_a_cold_cache_is_announced_once(tmp_path):
    """With a fresh numba cache the first run compiles for seconds: that time is compile_s,
    told once on stderr, while elapsed_s stays the integration alone, as in a warm run."""
    import json
    import os
    import subprocess
    import sys

    probe = ("import json\nfrom gyroviz import preset, simulate\n"
             "runs = [simulate(preset('paper'), 300.0).stats for _ in range(2)]\n"
             "print(json.dumps([[s.elapsed_s, s.compile_s, s.nfev] for s in runs]))")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    results = []
    for _ in range(2):  # a cold cache, then a warm one
        proc = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True,
                              timeout=600, check=True)
        results.append((json.loads(proc.stdout), proc.stderr))
    (cold, warm_in_memory), told = results[0]
    (warm, _), told_warm = results[1]
    assert told.count("compiling the integrator of the cubic model") == 1, told
    assert told_warm == ""
    assert cold[1] > 0.5 and cold[1] > 20 * cold[0]  # the compile took seconds and is not in elapsed_s
    assert cold[2] == warm[2] == warm_in_memory[2]
    # the integration itself costs the same cold or warm (well within a busy machine's noise)
    assert cold[0] < 10 * warm_in_memory[0] + 0.05
    assert warm_in_memory[1] < 0.01  # already in memory: nothing to prepare
