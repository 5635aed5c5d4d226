"""Kinematics, steady-state analysis, progress and the core's import boundary."""

import math
import subprocess
import sys

import numpy as np
import pytest

from gyroviz import Params, simulate
from gyroviz.core.kinematics import angular_velocities, orientations, quat_to_matrix
from gyroviz.core.progress import Progress
from gyroviz.core.steady import fit_harmonic, harmonic_envelope, settle_tau


def _Rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_orientations_are_the_active_intrinsic_z_x_y_sequence():
    rng = np.random.default_rng(1)
    psi, phi, theta = rng.uniform(-3, 3, (3, 20))
    o = orientations(psi, phi, theta)
    for k in range(20):
        g = _Rz(psi[k]) @ _Rx(phi[k])
        assert np.allclose(o.gimbal_matrix[k], g, atol=1e-14)
        assert np.allclose(o.plate_matrix[k], g @ _Ry(theta[k]), atol=1e-14)
    assert np.allclose(np.linalg.norm(o.plate_quat, axis=1), 1.0)


def _vee(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def test_eqs_1_2_are_the_body_angular_velocities_of_the_orientations():
    """Omega1 and Omega of eqs. (1)-(2) equal R^T dR/dt, differentiated numerically."""
    p = Params(omega_z=0.3, phi0=0.4, theta0=-0.3, dtheta0=0.2, c1=0, c2=0, f0=0, j4=0.4, j3=0.8, j2=-0.8)
    run = simulate(p, 30.0, model="exact", samples_per_period=64)
    h = 1e-5

    for k in range(10, len(run) - 10, 97):
        tau = run.tau[k]
        # angles linear in tau through the sample's values and rates: dR/dtau by the chain rule
        phi, dphi, theta, dtheta = run.phi[k], run.dphi[k], run.theta[k], run.dtheta[k]
        ang = lambda s: (p.omega_z * (tau + s), phi + dphi * s, theta + dtheta * s)  # noqa: E731
        o_plus, o_minus = orientations(*ang(h)), orientations(*ang(-h))
        o0 = orientations(*ang(0.0))
        dG = (o_plus.gimbal_matrix - o_minus.gimbal_matrix) / (2 * h)
        dP = (o_plus.plate_matrix - o_minus.plate_matrix) / (2 * h)
        w_gimbal = _vee(o0.gimbal_matrix.T @ dG)
        w_plate = _vee(o0.plate_matrix.T @ dP)
        eq1, eq2 = angular_velocities(p.omega_z, phi, dphi, theta, dtheta)
        assert np.allclose(w_gimbal, eq1, atol=1e-8)
        assert np.allclose(w_plate, eq2, atol=1e-8)


def test_quaternion_to_matrix_is_orthonormal():
    q = np.random.default_rng(2).normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    M = quat_to_matrix(q)
    assert np.allclose(M @ np.swapaxes(M, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(M), 1.0)


def test_harmonic_fit_ignores_the_third_harmonic_and_noise():
    p = 1.003
    tau = np.arange(0, 200 * 2 * np.pi / p, 2 * np.pi / p / 32)
    x = 0.7 * np.cos(p * tau - 0.4) + 0.05 * np.cos(3 * p * tau + 1) \
        + 1e-4 * np.random.default_rng(0).normal(size=tau.size)
    a, Psi = fit_harmonic(tau, x, p)
    assert a == pytest.approx(0.7, abs=1e-5)
    assert Psi == pytest.approx(0.4, abs=1e-4)


def test_envelope_and_settling_of_a_known_exponential_rise():
    p, T = 1.0, 500.0
    n = 32
    tau = np.arange(0, 2000 * 2 * np.pi, 2 * np.pi / n)
    amp = 1 - np.exp(-tau / T)
    x = amp * np.cos(p * tau - 0.3)
    env = harmonic_envelope(tau, x, 0.5 * x, p, n)
    assert np.allclose(env.a1, 1 - np.exp(-env.tau / T), atol=2e-3)
    assert np.allclose(env.a2, 0.5 * env.a1)
    assert np.allclose(env.Psi1[env.tau > 1000], 0.3, atol=1e-3)  # a rising amplitude skews early phases
    # the envelope stays within 1 % of 1 after tau = T ln 100, to one period
    assert settle_tau(env.tau, env.a1, 1.0, 0.01) == pytest.approx(T * math.log(100), abs=2 * math.pi * 1.5)


def test_unsettled_run_reports_nan():
    tau = np.linspace(0, 10, 11)
    assert math.isnan(settle_tau(tau, np.linspace(0, 1, 11), 2.0, 0.01))


def test_steady_state_refuses_more_periods_than_the_run_has():
    run = simulate(Params(), 100.0)
    with pytest.raises(ValueError, match="periods=200"):
        run.steady_state(periods=200)


def test_short_work_is_silent_and_disabled_progress_always(capsys):
    simulate(Params(), 50.0)
    assert capsys.readouterr().err == ""
    bar = Progress("x", 10.0, enabled=False, delay=0.0, interval=0.0)
    bar.update(5.0)
    bar.close()
    assert capsys.readouterr().err == ""


def test_the_core_imports_no_viewer_recorder_or_mesh_library():
    code = (
        "import pkgutil, importlib, sys, gyroviz.core as c\n"
        "for m in pkgutil.walk_packages(c.__path__, 'gyroviz.core.'): importlib.import_module(m.name)\n"
        "import gyroviz; gyroviz.simulate\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in {'rerun', 'mcap', 'trimesh', 'matplotlib'})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_steady_fit_uses_whole_periods_so_harmonics_leak_nothing():
    """A pure first plus third harmonic on simulate's grid (300 periods + the end sample): the
    fit over 200 periods must return the first harmonic exactly (6401 samples leaked 9e-8)."""
    from gyroviz.core.steady import steady_state

    p, n = 1.0, 32
    tau = np.arange(300 * n + 1) * (2 * np.pi / n)
    x = 0.3 * np.cos(p * tau - 0.4) - 0.3**3 / 32 * np.cos(3 * (p * tau - 0.4))
    ss = steady_state(tau, x, 0.5 * x, p, n, periods=200)
    assert ss.a1 == pytest.approx(0.3, abs=1e-13) and ss.Psi1 == pytest.approx(0.4, abs=1e-13)
    assert ss.settled and ss.drift_phi < 1e-12 and ss.settle_tau_phi == pytest.approx(np.pi, abs=1e-9)


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


@pytest.mark.parametrize("tty", [False, True])
def test_progress_writes_lines_every_few_seconds_off_a_terminal(monkeypatch, tty):
    import io

    from gyroviz.core import progress

    clock = _Clock()
    monkeypatch.setattr(progress.time, "perf_counter", clock)
    stream = io.StringIO()
    stream.isatty = lambda: tty
    bar = progress.Progress("work", 100.0, stream=stream)
    for step in range(1, 21):                 # 20 s of work, 5 units per second
        clock.now = float(step)
        bar.update(5.0 * step)
    bar.close()
    text = stream.getvalue()
    if tty:
        assert text.count("\r") == 20 - 1 + 1 and text.endswith("\n") and "100.0%" in text
    else:
        lines = text.splitlines()
        assert lines == ["work: 25% after 5 s, about 15 s to go", "work: 50% after 10 s, about 10 s to go",
                         "work: 75% after 15 s, about 5 s to go", "work: 100% after 20 s, about 0 s to go",
                         "work: done in 20 s"]
    quiet = io.StringIO()
    short = progress.Progress("short", 1.0, stream=quiet)
    short.update(1.0)
    short.close()
    assert quiet.getvalue() == ""             # work under the interval prints nothing
