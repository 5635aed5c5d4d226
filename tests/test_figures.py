"""Figures: written completely as PNG/SVG; a clear error without matplotlib; a clean core."""

import subprocess
import sys

import pytest

from gyroviz.errors import GyrovizError

pytest.importorskip("matplotlib")


@pytest.mark.slow
def test_figure5_is_written_completely(tmp_path):
    from gyroviz.figures import make_figures

    paths = make_figures(tmp_path, which=(5,), sweep_model="slowflow", sweep_points=6)
    assert sorted(p.name for p in paths) == ["fig5.png", "fig5.svg"]
    assert (tmp_path / "fig5.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (tmp_path / "fig5.svg").read_bytes()[:500]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig5.png", "fig5.svg"]   # no .part left behind


def test_figure4_small(tmp_path):
    from gyroviz.figures import _pyplot, figure4

    plt = _pyplot()
    fig = figure4(plt, tau_end=3e4, rtol=1e-8)
    assert len(fig.axes) == 3
    plt.close(fig)


def test_missing_matplotlib_is_one_clear_error(monkeypatch):
    from gyroviz import figures

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(GyrovizError, match="pip install"):
        figures.make_figures("unused")


def test_core_imports_no_heavy_layers():
    code = ("import sys, gyroviz.core.slowflow, gyroviz.core.analytic, gyroviz.core.response, "
            "gyroviz.core.sweep; bad = [m for m in ('matplotlib', 'rerun', 'mcap', 'trimesh') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_bad_workers_get_one_line_and_write_nothing(tmp_path, capsys):
    from gyroviz.cli import main

    out = tmp_path / "figs"
    assert main(["figures", "--workers", "-1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers -1 is not allowed" in err[0], err
    assert not out.exists()
