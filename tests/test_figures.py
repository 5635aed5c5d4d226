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


def test_figure5_steps_still_settling_keep_their_sweeps_marker_in_one_legend_entry(monkeypatch):
    """Down-sweep steps reported still settling are drawn as filled down-triangles (not as the
    up-sweep's marker); the legend has one entry for them, showing just that marker."""
    import dataclasses

    import numpy as np
    from matplotlib.lines import Line2D

    import gyroviz.core.sweep as sweep_mod
    from gyroviz.core.study import SETTLED, SETTLING
    from gyroviz.figures import CUT_LABEL, CUT_MS, _pyplot, figure5

    real = sweep_mod.sweep
    cut: list[tuple[float, float]] = []

    def sweep(params, sigma, direction="up", model="slowflow", **kw):
        sw = real(params, sigma, direction, model, **kw)
        if direction != "down" or len(sw) < 4:
            return sw
        cls = sw.classes.copy()
        pick = np.flatnonzero(cls == SETTLED)[1:3]
        cls[pick] = SETTLING
        cut.extend(zip(sw.sigma[pick], sw.a1[pick]))
        return dataclasses.replace(sw, classes=cls)

    monkeypatch.setattr(sweep_mod, "sweep", sweep)
    plt = _pyplot()
    fig = figure5(plt, "slowflow", 6)
    try:
        assert cut
        filled = [ln for ln in fig.axes[0].get_lines() if ln.get_marker() in ("^", "v", "s")
                  and ln.get_markerfacecolor() != "none"]
        assert {ln.get_marker() for ln in filled} == {"v"}
        drawn = {(float(x), float(y)) for ln in filled for x, y in zip(ln.get_xdata(), ln.get_ydata())}
        assert drawn == {(float(x), float(y)) for x, y in cut}
        assert all(ln.get_markersize() == CUT_MS for ln in filled)
        (legend,) = fig.legends
        assert [t.get_text() for t in legend.get_texts()].count(CUT_LABEL) == 1
        keys = [ln for ln in legend.findobj(Line2D) if ln.get_marker() in ("^", "v", "s")
                and ln.get_markerfacecolor() != "none"]
        assert [ln.get_marker() for ln in keys] == ["v"] and keys[0].get_markersize() == CUT_MS
    finally:
        plt.close(fig)
