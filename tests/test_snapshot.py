"""Headless screenshots of the real viewer: the 3D view is drawn and shows the plate."""

from __future__ import annotations

import numpy as np
import pytest

rr = pytest.importorskip("rerun")

from gyroviz.core.simulate import simulate
from gyroviz.presets import get_preset
from gyroviz.viewer import build_blueprint, log_run
from gyroviz.viewer.snapshot import parse_size, snapshot, vulkan_available

ok, where = vulkan_available()
pytestmark = pytest.mark.skipif(not ok, reason=f"no Vulkan driver in {where}: apt-get install mesa-vulkan-drivers "
                                               "(.ci/run installs it)")


def _orange(img: np.ndarray) -> np.ndarray:
    """Pixels of the plate's orange (235, 125, 30) under any lighting: red well above blue,
    green in between."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (r > 120) & (r - b > 90) & (g > 0.3 * r) & (g < 0.8 * r)


def test_snapshot_of_the_3d_view(tmp_path):
    from PIL import Image

    params = get_preset("paper").params
    run = simulate(params, 3000.0, samples_per_period=16)
    rec = rr.RecordingStream("gyroviz-test", recording_id="snap")
    rec.save(tmp_path / "s.rrd")
    info = log_run(run, recording=rec, exaggerate=50)
    rec.send_blueprint(build_blueprint(exaggerate=info.exaggerate, exaggerate_turn=info.exaggerate_turn,
                                       response_plot=False, residuals=False, size=info.size))
    rec.flush()
    rec.disconnect()
    out = snapshot(tmp_path / "s.rrd", tmp_path / "s.png", time_s=0.1, size=(900, 600), view="device 3D",
                   timeout=150)
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert img.std() > 10, "the 3D view is blank"
    assert _orange(img).sum() > 200, "the plate's orange is not in the 3D view"


def test_parse_size():
    assert parse_size("1600x900") == (1600, 900)
    with pytest.raises(Exception, match="WIDTHxHEIGHT"):
        parse_size("big")


@pytest.fixture(scope="module")
def compare_rrd(tmp_path_factory):
    """A two-run compare saved as .rrd: a layout with tabs, background views and text views."""
    import dataclasses
    import subprocess
    import sys

    from gyroviz.recording import Recorder

    out = tmp_path_factory.mktemp("snapcmp")
    paths = []
    for name, sigma in (("a", 0.0), ("b", 1e-4)):
        params = dataclasses.replace(get_preset("paper").params, sigma=sigma)
        with Recorder(out, name, params=params, preset="paper",
                      solver={"tau_end": 2000.0, "samples_per_period": 16, "rtol": 1e-10, "atol": 1e-14}) as rec:
            rec.finish(simulate(params, 2000.0, samples_per_period=16, callback=rec.on_samples))
        paths.append(str(rec.path))
    rrd = out / "c.rrd"
    done = subprocess.run([sys.executable, "-m", "gyroviz", "compare", *paths, "--save", str(rrd)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    return rrd


def _png_size(path) -> tuple[int, int]:
    from PIL import Image

    with Image.open(path) as im:
        return im.size


@pytest.mark.slow  # one headless viewer per view: about two minutes
def test_every_listed_view_snapshots_at_the_asked_size(compare_rrd, tmp_path):
    """Each view and tab `list_views` reports, background tabs included, gives a PNG of --size."""
    from gyroviz.viewer.snapshot import list_views

    views = list_views(compare_rrd, timeout=120)
    names = [n for n, _, _ in views]
    assert len(views) >= 15 and "energy parts" in names and any("Δa₁" in n for n in names)
    size = (640, 420)
    for i, (name, kind, _) in enumerate(views):
        out = snapshot(compare_rrd, tmp_path / f"v{i}.png", size=size, view=name, timeout=120)
        assert _png_size(out) == size, (name, kind)
        if kind == "TimeSeries":
            img = np.asarray(Image_open(out))
            assert img.std() > 3, f"{name} is blank"


def Image_open(path):
    from PIL import Image

    return Image.open(path).convert("RGB")


def test_unknown_view_is_one_line_listing_the_views(compare_rrd, tmp_path):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "gyroviz", "snapshot", str(compare_rrd), "--out",
                          str(tmp_path / "x.png"), "--view", "no such view"], capture_output=True, text=True, check=False)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "'no such view' is not in the layout" in lines[0] and "'energy parts'" in lines[0]
    assert not (tmp_path / "x.png").exists()
    listed = subprocess.run([sys.executable, "-m", "gyroviz", "snapshot", str(compare_rrd), "--list-views"],
                            capture_output=True, text=True, check=False)
    assert listed.returncode == 0 and "energy parts\ttab" in listed.stdout


def test_whole_window_keeps_the_asked_size(compare_rrd, tmp_path):
    out = snapshot(compare_rrd, tmp_path / "w.png", size=(900, 560), timeout=120)
    assert _png_size(out) == (900, 560)
