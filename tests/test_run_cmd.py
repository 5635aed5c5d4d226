"""`gyroviz run` / `view` without a display: saves, explains, never hangs."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

GYROVIZ = [sys.executable, "-m", "gyroviz"]


def _no_display_env():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["RERUN_ANALYTICS"] = "0"
    return env


def _run(args, cwd, timeout=180):
    return subprocess.run(GYROVIZ + args, cwd=cwd, env=_no_display_env(), capture_output=True, text=True,
                          timeout=timeout)


def test_run_without_arguments_records_and_explains(tmp_path):
    """The README's first command: the paper preset until steady state, no display: the
    recording alone, and the command that shows it."""
    p = _run(["run"], tmp_path)
    assert p.returncode == 0, p.stderr
    rrd = list((tmp_path / "recordings").glob("*.rrd"))
    mcap = list((tmp_path / "recordings").glob("*.mcap"))
    assert rrd == [] and len(mcap) == 1
    assert "no display" in p.stdout and f"gyroviz view recordings/{mcap[0].name}" in p.stdout
    assert "preset paper" in p.stdout and "settles at" in p.stdout
    assert not list((tmp_path / "recordings").glob("*.part"))


def test_run_saved_by_the_process_itself_is_whole(tmp_path):
    """`gyroviz run --save` as its own process, which ends without the interpreter's teardown:
    the .rrd and the MCAP are complete (no .part left), the .rrd reads back with the run's
    every sample index covered, and the MCAP loads with every sample."""
    from rerun.chunk import RrdReader

    from gyroviz.recording import load

    rrd = tmp_path / "x.rrd"
    p = _run(["run", "--headless", "--save", str(rrd), "--tau-end", "3000", "--out", str(tmp_path)], tmp_path)
    assert p.returncode == 0, p.stderr
    assert not list(tmp_path.glob("*.part")) and rrd.is_file()
    (mcap,) = tmp_path.glob("*.mcap")
    run = load(mcap).run
    samples = set()
    for chunk in RrdReader(str(rrd)).store().stream().to_chunks():
        rb = chunk.to_record_batch()
        if str(chunk.entity_path) == "/plots/phi/phi" and "sample" in rb.schema.names:
            samples.update(rb.column("sample").to_pylist())
    assert samples and min(samples) == 0 and max(samples) == len(run) - 1


@pytest.fixture
def no_display(monkeypatch, tmp_path):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_run_options_name_out_save(no_display, capsys):
    from gyroviz.cli import main

    tmp_path = no_display
    assert main(["run", "--tau-end", "2000", "--name", "short", "--out", "recs", "--save", "view.rrd",
                 "--exaggerate", "1"]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "recs" / "short.mcap").exists() and (tmp_path / "view.rrd").exists()
    assert "3D angles ×1," in out and "--save view.rrd: saved view.rrd" in out
    assert main(["run", "--tau-end", "2000", "--name", "other", "--out", "recs", "--save", "view.rrd"]) != 0
    err = capsys.readouterr().err
    assert "never overwritten" in err and "Traceback" not in err
    assert not (tmp_path / "recs" / "other.mcap").exists() and not list((tmp_path / "recs").glob("*.part"))


def test_connect_to_nothing_is_one_clear_error(no_display, capsys):
    from gyroviz.cli import main

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["run", "--tau-end", "2000", "--out", "r", "--connect", str(port)]) != 0
    assert "no viewer listens" in capsys.readouterr().err
    assert not (no_display / "r").exists() or not any((no_display / "r").iterdir())


def test_bad_exaggeration_is_refused(no_display, capsys):
    from gyroviz.cli import main

    assert main(["run", "--tau-end", "2000", "--out", "r", "--exaggerate", "-3"]) == 2
    assert "exaggerate" in capsys.readouterr().err


def test_view_refuses_what_it_cannot_open(no_display, capsys):
    from gyroviz.cli import main

    assert main(["view", "missing.rrd"]) != 0
    assert "does not exist" in capsys.readouterr().err
    (no_display / "a.mcap").write_bytes(b"")
    assert main(["view", "a.mcap"]) != 0
    assert "is empty" in capsys.readouterr().err


def _gimbal_angles(rrd):
    """(sample index, rotation angle about x) of the logged gimbal poses."""
    import numpy as np
    import pyarrow as pa
    from rerun.chunk import RrdReader

    from gyroviz.viewer import entities as E

    batches = [ch.to_record_batch() for ch in RrdReader(rrd).store().stream()
               if ch.entity_path == "/" + E.GIMBAL and not ch.is_static]
    batches = [b for b in batches if "sample" in b.schema.names]  # the strobe poses are chunks of their own
    table = pa.concat_tables([pa.Table.from_batches([b]) for b in batches])
    order = np.argsort(table.column("sample").to_numpy(), kind="stable")
    q = np.asarray(table.column("Transform3D:quaternion").combine_chunks().flatten().flatten().to_numpy(
        zero_copy_only=False), float).reshape(-1, 4)[order]
    return table.column("sample").to_numpy()[order], 2 * np.arctan2(q[:, 0], q[:, 3])


def test_replay_keeps_the_recorded_exaggeration(no_display, capsys):
    """A run recorded at x7 replays at x7 (the factor in its metadata), unless another is asked for."""
    import numpy as np

    from gyroviz.cli import main
    from gyroviz.recording import load

    assert main(["run", "--tau-end", "2000", "--name", "k7", "--out", "recs", "--exaggerate", "7",
                 "--save", "live.rrd"]) == 0
    phi = load(no_display / "recs" / "k7.mcap").run.phi
    for extra, k in (([], 7.0), (["--exaggerate", "3"], 3.0)):
        out = no_display / f"replay{k:g}.rrd"
        assert main(["replay", "recs/k7.mcap", "--save", str(out), *extra]) == 0
        assert f"3D angles ×{k:g}" in capsys.readouterr().out
        idx, angle = _gimbal_angles(out)
        assert np.allclose(angle, k * phi[idx], atol=1e-6)  # float32 quaternions
    live_idx, live = _gimbal_angles(no_display / "live.rrd")
    idx, replayed = _gimbal_angles(no_display / "replay7.rrd")
    assert np.array_equal(live_idx, idx) and np.allclose(live, replayed, atol=1e-7)


def test_analytic_panel_costs_little(no_display, capsys):
    """--analytic adds the error panel from per-period checks: the plotted point count grows by
    two series of one point per checked period, not by two full-resolution curves."""
    from rerun.chunk import RrdReader

    from gyroviz.cli import main
    from gyroviz.viewer import entities as E

    assert main(["run", "--tau-end", "3000", "--out", "recs", "--analytic", "--save", "a.rrd"]) == 0
    rows = {}
    for ch in RrdReader(no_display / "a.rrd").store().stream():
        if not ch.is_static:
            rows[ch.entity_path] = rows.get(ch.entity_path, 0) + ch.num_rows
    n_phi = rows["/" + E.PHI + "/phi"]
    for path in E.ERRORS:
        assert 0 < rows["/" + path] <= n_phi / 16 + 2  # one per drive period (32 samples each) at most


def test_preload_imports_what_logging_needs():
    """`_preload` (run beside the integration) imports rerun and makes its first conversions:
    logging the scene afterwards imports no new module on the main thread, and pandas, which
    pyarrow would load on its first conversion, is never loaded (and can still be imported)."""
    code = """
import sys
import numpy as np
from gyroviz.cli.run_cmd import _preload
assert "rerun" not in sys.modules
_preload()
assert "rerun" in sys.modules
import rerun as rr
before = set(sys.modules)
rec = rr.RecordingStream("preload-test")
rec.memory_recording()
rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, recording=rec)
rr.log("label", rr.Points3D([[0.0, 0.0, 0.0]], radii=0.0, labels=["a"], show_labels=True, colors=(1, 2, 3)),
       static=True, recording=rec)
rr.send_columns("pose", indexes=[rr.TimeColumn("t", duration=np.zeros(2))],
                columns=rr.Transform3D.columns(quaternion=np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))), recording=rec)
new = sorted(m for m in set(sys.modules) - before if not m.startswith("gyroviz"))
assert not new, new
assert "pandas" not in sys.modules
try:
    import pandas
except ImportError:  # not installed: nothing more to check
    pass
else:
    assert "pandas" in sys.modules
"""
    p = subprocess.run([sys.executable, "-c", code], env=_no_display_env(), capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
