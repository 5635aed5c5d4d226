"""Movie rendering speed: `gyroviz movie --preset beating` (10 s, 1280x720, 30 fps).

Prints the whole clip's time (simulation excluded), the frames per second rendered and
encoded, and, as the baseline measured in the same run, ffmpeg encoding the same number of
blank frames alone (what rendering adds on top of the encoder). Repeats interleaved,
medians.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

REPEATS = 3


def _encode_only(path: Path, frames: int, size=(1280, 720), fps: float = 30.0) -> float:
    import imageio_ffmpeg

    t0 = time.perf_counter()
    w = imageio_ffmpeg.write_frames(str(path), size, fps=fps, codec="libx264", quality=7, macro_block_size=2,
                                    output_params=["-preset", "veryfast"], ffmpeg_log_level="error")
    w.send(None)
    blank = np.zeros((size[1], size[0], 3), np.uint8)
    for j in range(frames):
        blank[:, :, 0] = j % 256
        w.send(blank)
    w.close()
    return time.perf_counter() - t0


def main() -> None:
    from gyroviz.core.simulate import simulate
    from gyroviz.movie import MovieSpec, render_movie
    from gyroviz.presets import get_preset

    preset = get_preset("beating")
    t0 = time.perf_counter()
    run = simulate(preset.params, preset.tau_end)
    print(f"beating run: {len(run):,} samples simulated in {time.perf_counter() - t0:.1f} s (not counted below)")
    spec = MovieSpec()
    clip, base = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(REPEATS):
            base.append(_encode_only(Path(tmp) / f"blank{r}.mp4", spec.frames))
            res = render_movie(run, Path(tmp) / f"clip{r}.mp4", spec)
            clip.append(res.elapsed_s)
    c, b = statistics.median(clip), statistics.median(base)
    print(f"clip: {spec.frames} frames {spec.width}x{spec.height} at {spec.fps:g} fps ({spec.duration_s:g} s)")
    print(f"  render + encode: median {c:.2f} s  ({spec.frames / c:.1f} frames/s)   runs {', '.join(f'{v:.2f}' for v in clip)}")
    print(f"  encode blank frames only (baseline): median {b:.2f} s ({spec.frames / b:.1f} frames/s)")
    print(f"  ratio clip / encode-only: {c / b:.2f}   goal: the clip in <= 180 s")


if __name__ == "__main__":
    main()
