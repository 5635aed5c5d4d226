"""Streamed runs and solver settings: a streamed recording equals the in-memory one bit for
bit (read with the mcap library's reader), the memory of a streamed run does not grow with
its length (peak RSS of a subprocess), the settings are checked once and carried along."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gyroviz.core.settings import SolverSettings
from gyroviz.core.simulate import Run, StreamedRun, simulate
from gyroviz.core.window import Window
from gyroviz.errors import ParameterError, RecordingError
from gyroviz.presets import get_preset
from gyroviz.recording import Recorder, load

ROOT = Path(__file__).resolve().parent.parent
PARAMS = get_preset("paper").params


def _messages(path: Path) -> list[tuple[str, int, int, bytes]]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.sequence, bytes(m.data)) for _, c, m in make_reader(f).iter_messages()]


def _record(tmp_path: Path, name: str, settings: SolverSettings, keep: bool):
    with Recorder(tmp_path, name, params=PARAMS, preset="paper", solver=settings) as rec:
        run = simulate(PARAMS, settings=settings, callback=rec.on_samples, keep=keep, progress=False)
        return run, rec.finish(run, None)


def test_streamed_recording_equals_in_memory_bit_for_bit(tmp_path):
    settings = SolverSettings(30000.0)  # 152,790 samples: several chunks and a partial last one
    whole, a = _record(tmp_path, "whole", settings, keep=True)
    streamed, b = _record(tmp_path, "streamed", settings, keep=False)
    assert isinstance(whole, Run) and isinstance(streamed, StreamedRun)
    assert len(streamed) == len(whole)
    assert [getattr(streamed.stats, k) for k in ("steps", "rejected", "nfev")] == \
        [getattr(whole.stats, k) for k in ("steps", "rejected", "nfev")]
    assert streamed.tau_last == whole.tau[-1]
    np.testing.assert_array_equal(streamed.end, [whole.phi[-1], whole.dphi[-1], whole.theta[-1], whole.dtheta[-1]])
    ma, mb = _messages(a), _messages(b)
    assert len(ma) == len(mb) > 20 and ma == mb  # samples, views, frames, scene, envelope
    back = load(b).run  # and the streamed file reads back to the in-memory run
    for key in ("tau", "phi", "dphi", "theta", "dtheta"):
        np.testing.assert_array_equal(getattr(back, key), getattr(whole, key))
    assert back.settings == whole.settings == settings


_WARM = "from gyroviz.core import dop853; from gyroviz.core.equations import MODELS; dop853.prepare(MODELS['cubic'])"
_CHILD = """
import json, sys
from gyroviz.core.settings import SolverSettings
from gyroviz.core.simulate import simulate
from gyroviz.presets import get_preset
from gyroviz.recording import Recorder
params = get_preset("paper").params
settings = SolverSettings(float(sys.argv[2]))
keep = sys.argv[3] == "1"
with Recorder(sys.argv[1], f"m{sys.argv[2]}{int(keep)}", params=params, solver=settings) as rec:
    run = simulate(params, settings=settings, callback=rec.on_samples, keep=keep, progress=False)
    rec.finish(run, None)
# VmHWM, the high-water mark of this program's own memory: ru_maxrss would also carry the
# parent's resident size at fork time across exec (Linux keeps it in the rusage)
hwm = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:"))
print(json.dumps([len(run), hwm * 1024]))
"""


@pytest.mark.slow
def test_peak_memory_of_a_streamed_run_does_not_grow_with_its_length(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}

    def peak(tau_end: float, keep: bool) -> tuple[int, int]:
        out = subprocess.run([sys.executable, "-c", _CHILD, str(tmp_path), repr(tau_end), "1" if keep else "0"],
                             env=env, check=True, capture_output=True, text=True).stdout
        return tuple(json.loads(out.strip().splitlines()[-1]))

    # compiled (or loaded) once before: a compilation's own peak would hide the runs'
    subprocess.run([sys.executable, "-c", _WARM], env=env, check=True)
    (n1, kept1), (n2, kept2) = peak(4e5, True), peak(1.2e6, True)
    (_, streamed1), (_, streamed2) = peak(4e5, False), peak(1.2e6, False)
    grown = n2 - n1  # 4.07 M samples more
    # in memory the peak grows by at least the 40 bytes a sample of tau and y take...
    figures = f"peaks in memory {kept1 / 2**20:.0f}, {kept2 / 2**20:.0f} MB; streamed {streamed1 / 2**20:.0f}, " \
              f"{streamed2 / 2**20:.0f} MB"
    assert kept2 - kept1 > 0.8 * 40 * grown, figures
    # ... streamed by less than 2 bytes a sample (a fixed window; the chunk index grows a little)
    assert streamed2 - streamed1 < 2 * grown, figures
    assert streamed2 < 600 * 2**20, figures


def test_window_gives_back_only_below_the_mark():
    w2 = Window(10_000, 0.5)
    w2.fill_tau(0, 10_000)
    w2.y[:] = 1.0
    w2.release(6000)
    assert np.all(w2.y[:, 6000:] == 1.0)  # at and above the mark: intact, every row
    # whole pages below it are given back (read as zeros); a row keeps the page it shares
    # with the end of the row before (at most 512 samples)
    assert np.all(w2.y[:, 512:5000] == 0.0) and np.all(w2.y[0, :5000] == 0.0)
    assert np.all(w2.tau[:5000] == 0.0)
    np.testing.assert_array_equal(w2.tau[6000:], np.arange(6000, 10_000) * 0.5)  # bit for bit arange(n) * dtau
    w2.release(9000)  # again, from the last mark: the page it started in goes too
    assert np.all(w2.y[:, 512:8500] == 0.0) and np.all(w2.y[:, 9000:] == 1.0)


def test_solver_settings_are_checked_once_with_one_line_each():
    for kwargs, match in (({"tau_end": -1.0}, "tau_end=-1.0 is not allowed"),
                          ({"tau_end": 1e3, "model": "linear"}, "model='linear' is not allowed"),
                          ({"tau_end": 1e3, "samples_per_period": 3},
                           "samples_per_period=3 is not allowed: an integer >= 4"),
                          ({"tau_end": 1e3, "rtol": 1e-16}, "rtol=1e-16 is not allowed: 1e-15 <= rtol < 1"),
                          ({"tau_end": 1e3, "atol": 0.0}, "atol=0.0 is not allowed: 0 < atol < 1")):
        with pytest.raises(ParameterError, match=match):
            SolverSettings(**kwargs)
    # the keyword form of simulate goes through the same check
    with pytest.raises(ParameterError, match="samples_per_period=3 is not allowed"):
        simulate(PARAMS, 100.0, samples_per_period=3)
    s = SolverSettings(100, samples_per_period=np.int64(16))
    assert type(s.tau_end) is float and type(s.samples_per_period) is int
    with pytest.raises(ParameterError, match=r"tau_end=5\.0 is not allowed with settings"):
        simulate(PARAMS, 5.0, settings=s)
    with pytest.raises(ParameterError, match="keep=False is not allowed without a callback"):
        simulate(PARAMS, settings=s, keep=False)
    run = simulate(PARAMS, settings=s, progress=False)
    assert run.settings is s and run.samples_per_period == 16
    assert len(run) == s.samples(PARAMS.drive_period) and run.tau[-1] <= 100.0 < run.tau[-1] + s.dtau(PARAMS.drive_period)


def test_recording_that_does_not_fit_on_the_disk_is_refused_before_any_file(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 10**7, 10**7))
    settings = SolverSettings(1e9)  # 5 G samples, no memory bound when streamed: the disk is the bound
    with pytest.raises(RecordingError, match=r"needs about .* GB .* which has 0.01 GB free"), \
            Recorder(tmp_path, "big", params=PARAMS, solver=settings):
        pass
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ParameterError, match="model='exact' is not allowed: the solver settings are for 'cubic'"):
        Recorder(tmp_path, "m", params=PARAMS, model="exact", solver=settings)


def test_drawn_meshes_from_the_cache_are_the_built_ones_bit_for_bit(tmp_path, monkeypatch):
    from gyroviz.viewer import motion

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    true, _ = motion.device_meshes()
    assert motion._cached_drawn(100.0, true) is None  # nothing stored yet
    built = motion._build_drawn(100.0, true)
    motion._store_drawn(100.0, built)
    assert len(list((tmp_path / "gyroviz").glob("drawn-meshes-*.npz"))) == 1
    cached = motion._cached_drawn(100.0, true)
    assert cached.keys() == built.keys() == true.keys()
    for body, m in built.items():
        c = cached[body]
        assert c.color == m.color
        for f in ("positions", "normals", "vertex_colors"):
            assert getattr(c, f).dtype == getattr(m, f).dtype
            np.testing.assert_array_equal(getattr(c, f), getattr(m, f))
    # the drawn gap is deeper than the true one: the substrate's mesh differs from the true one
    assert not np.array_equal(built["substrate"].positions, true["substrate"].positions)


@pytest.mark.parametrize("model", ["cubic", "exact"])
def test_energies_computed_beside_the_integration_equal_the_later_ones(model):
    settings = SolverSettings(3000.0, model)  # 15,279 samples: one whole block and a partial one
    later = simulate(PARAMS, settings=settings, progress=False).energy
    beside = simulate(PARAMS, settings=settings, progress=False, energy=True)
    assert "energy" in beside.__dict__  # already there, not computed on first use
    assert {"drive", "sense"} <= set(beside.energy.__dict__)  # the mode sums too
    for name in ("kin_drive", "pot_drive", "kin_sense", "pot_sense", "total", "jacobi", "drive", "sense"):
        np.testing.assert_array_equal(getattr(beside.energy, name), getattr(later, name))
    np.testing.assert_array_equal(later.drive, later.kin_drive + later.pot_drive)
    np.testing.assert_array_equal(later.sense, later.kin_sense + later.pot_sense)
    with pytest.raises(ParameterError, match="energy=True is not allowed with keep=False"):
        simulate(PARAMS, settings=settings, energy=True, keep=False, callback=lambda *a: None)


@pytest.mark.parametrize("tau_end, spp", [(30000.0, 30), (600.0, 32), (3.0, 32)])
def test_end_state_kept_while_streaming_equals_the_whole_runs(tau_end, spp):
    """`SteadyStream` in a streamed run's callback gives `Run.end_state()` of the same run
    kept in memory, field for field: blocks of 8,192 samples that cut drive periods (30
    samples a period), a run of fewer than 200 periods, one shorter than a period (None)."""
    from gyroviz.core.streamed_steady import SteadyStream

    settings = SolverSettings(tau_end, samples_per_period=spp)
    whole = simulate(PARAMS, settings=settings, progress=False)
    seen = []
    stream = SteadyStream(PARAMS.p, spp, then=lambda start, stop, tau, y: seen.append(stop) or stop)
    streamed = simulate(PARAMS, settings=settings, progress=False, callback=stream, keep=False)
    assert len(streamed) == len(whole) == seen[-1]
    want, got = whole.end_state(), stream.end_state(PARAMS.drive_period)
    if want is None:
        assert got is None and tau_end < PARAMS.drive_period
        return
    assert len(seen) > 1 or len(whole) < 8192
    for name, value in want.__dict__.items():
        np.testing.assert_array_equal(getattr(got, name), value, err_msg=name)
    for name in ("tau", "a1", "a2"):
        np.testing.assert_array_equal(getattr(stream.envelope(), name), getattr(whole.envelope(), name))


def test_simulate_record_streams_past_the_in_memory_bound(tmp_path, monkeypatch, capsys):
    """`simulate --record` streams: a run past the in-memory sample bound is recorded, with the
    summary of the same run kept in memory; without --record it is refused."""
    import gyroviz.core.simulate as core
    from gyroviz.cli import main

    monkeypatch.chdir(tmp_path)
    args = ["simulate", "--tau-end", "20000", "--json"]
    whole = json.loads((main(args), capsys.readouterr().out)[1])
    monkeypatch.setattr(core, "MAX_SAMPLES", 50_000)  # the run has 101,860 samples
    assert main(args) == 2
    assert "at most 50000 are allowed in memory" in capsys.readouterr().err
    assert main([*args, "--record", "--name", "long"]) == 0
    streamed = json.loads(capsys.readouterr().out)
    assert streamed.pop("recording").endswith("long.mcap")
    whole.pop("elapsed_s"), streamed.pop("elapsed_s")
    assert streamed == whole and whole["samples"] > 50_000
    back = load(tmp_path / "recordings" / "long.mcap").run
    assert len(back) == whole["samples"] and back.tau[-1] == whole["tau_end"]


def test_concurrent_runs_restore_the_switch_interval():
    """Runs integrating at once on threads (a study's) shorten the interpreter's switch interval
    while any of them integrates, and the last to end restores the one from before: here a
    long run starts while a short one integrates and ends after it."""
    import sys
    import threading

    before = sys.getswitchinterval()
    long_started, short_done = threading.Event(), threading.Event()
    after_short: list[float] = []

    def long_cb(*a):
        long_started.set()
        if short_done.is_set():
            after_short.append(sys.getswitchinterval())

    long_run = threading.Thread(target=lambda: simulate(PARAMS, 60000.0, progress=False, callback=long_cb))

    def short_cb(*a):
        if not long_run.is_alive() and not long_started.is_set():
            long_run.start()
            assert long_started.wait(60)

    simulate(PARAMS, 30000.0, progress=False, callback=short_cb)  # long enough to be integrating still
    short_done.set()
    long_run.join()
    assert after_short and after_short[0] < before  # still shortened while the long run integrates
    assert sys.getswitchinterval() == before
