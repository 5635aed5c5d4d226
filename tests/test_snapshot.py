"""Headless screenshots of the real viewer: the 3D view is drawn and shows the plate."""

from __future__ import annotations

import numpy as np
import pytest

rr = pytest.importorskip("rerun")

from gyroviz.core.simulate import simulate
from gyroviz.errors import ParameterError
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
    with pytest.raises(ParameterError, match="WIDTHxHEIGHT"):
        parse_size("big")
