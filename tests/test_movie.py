"""`gyroviz movie`: the MP4 read back with imageio (frame count, size, where the frames change)."""

from __future__ import annotations

import math

import numpy as np
import pytest

iio = pytest.importorskip("imageio.v3")
pytest.importorskip("imageio_ffmpeg")
pytest.importorskip("matplotlib")

from gyroviz.cli import main
from gyroviz.core.simulate import simulate
from gyroviz.errors import ParameterError
from gyroviz.movie import MovieSpec, plan_frames, render_movie
from gyroviz.presets import get_preset


@pytest.fixture(scope="module")
def run():
    return simulate(get_preset("beating").params, 3000.0, samples_per_period=32)


@pytest.fixture(scope="module")
def movie(run, tmp_path_factory):
    out = tmp_path_factory.mktemp("movie") / "m.mp4"
    spec = MovieSpec(width=480, height=270, fps=12, duration_s=2.0)
    res = render_movie(run, out, spec, gif=out.with_suffix(".gif"))
    return res, spec, iio.imread(out, index=None), iio.imread(out.with_suffix(".gif"), index=None)


def test_mp4_has_the_asked_frames_and_size(movie):
    res, spec, frames, _ = movie
    assert frames.shape == (spec.frames, 270, 480, 3) == (24, 270, 480, 3)
    assert res.frames == 24 and res.exaggerate == 50


def test_frames_change_where_the_device_moves(movie):
    _, _spec, frames, _ = movie
    f = frames.astype(float)
    diff = np.abs(f[1:] - f[:-1]).mean(axis=(0, 3))  # mean change per pixel over the clip
    h, w = diff.shape
    device = diff[int(0.25 * h):int(0.75 * h), int(0.1 * w):int(0.45 * w)]  # the gimbal and plate
    label = diff[int(0.9 * h):, :int(0.4 * w)]                              # the fixed labels
    substrate_far_corner = diff[int(0.85 * h):int(0.9 * h), int(0.45 * w):int(0.55 * w)]
    assert device.mean() > 5 * max(label.mean(), 0.2)
    assert substrate_far_corner.mean() < device.mean() / 5
    # the cursor moves across the plots: its column of largest change drifts right frame by frame
    right = np.abs(f[1:] - f[:-1])[:, :, int(0.6 * w):].mean(axis=(1, 3))
    cols = right.argmax(axis=1)
    assert np.all(np.diff(cols[2:-2]) >= 0) and cols[-2] > cols[1]


def test_the_strobe_shows_the_carrier_at_the_asked_rate(run):
    spec = MovieSpec(width=320, height=180, fps=30, duration_s=1.0, carrier_hz=1.0)
    plan = plan_frames(run, spec)
    T = run.params.drive_period
    phase = np.mod(plan.tau_pose / T, 1.0)
    # one drive period per frame at most, sliding by carrier_hz / fps of a period per frame
    steps = np.mod(np.diff(phase), 1.0)
    assert np.allclose(steps[steps > 1e-9], 1.0 / 30, atol=1e-9)
    k = np.floor(plan.t * run.params.omega1 / T)
    assert np.array_equal(np.floor(plan.tau_pose / T + 1e-12)[:-1], k[:-1])


def test_gif_is_written_when_asked(movie):
    _, spec, _, gif = movie
    assert gif.shape[0] == math.ceil(spec.frames / math.ceil(spec.fps / 15)) and gif.shape[1:3] == (270, 480)


@pytest.mark.parametrize("args, message", [
    (["--size", "1281x720"], "--size '1281x720' is not allowed: even sides"),
    (["--size", "big"], "--size 'big' is not allowed: WIDTHxHEIGHT"),
    (["--fps", "0"], "fps=0.0 is not allowed: a number from 1 to 120"),
    (["--duration", "-1"], "duration=-1.0 s is not allowed"),
    (["--carrier-hz", "20"], "carrier rate 20.0 Hz is not allowed"),
    (["--exaggerate", "-2"], "--exaggerate='-2' is not allowed"),
])
def test_bad_options_get_one_clear_line(tmp_path, capsys, args, message):
    out = tmp_path / "x.mp4"
    assert main(["movie", "--preset", "beating", "--tau-end", "300", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not out.exists()


def test_an_existing_movie_is_not_overwritten(tmp_path, run, capsys):
    out = tmp_path / "keep.mp4"
    out.write_bytes(b"mine")
    with pytest.raises(ParameterError, match="exists: not overwritten"):
        render_movie(run, out, MovieSpec(width=320, height=180, fps=10, duration_s=1.0))
    assert out.read_bytes() == b"mine"


def test_cli_writes_the_clip_and_reports_progress_off_a_terminal(tmp_path, capsys, monkeypatch):
    import gyroviz.cli.movie_cmd as mc

    monkeypatch.setattr(mc, "PROGRESS_EVERY_S", 0.0)
    out = tmp_path / "c.mp4"
    assert main(["movie", "--preset", "beating", "--tau-end", "600", "--out", str(out), "--size", "320x180",
                 "--fps", "10", "--duration", "1"]) == 0
    cap = capsys.readouterr()
    assert "frame 10/10 (100 %)" in cap.err and cap.err.count("\n") >= 2 and "\r" not in cap.err
    assert "wrote" in cap.out and iio.imread(out, index=None).shape == (10, 180, 320, 3)
